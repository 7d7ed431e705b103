# expect: grains.count: Input should be a valid integer (got True)
grains: {count: true}
