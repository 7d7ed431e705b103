# expect: grains.count: Input should be a valid integer
grains: {count: ten}
