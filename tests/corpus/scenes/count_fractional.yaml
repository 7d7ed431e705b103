# expect: grains.count: Input should be a valid integer (got 10.5)
grains: {count: 10.5}
