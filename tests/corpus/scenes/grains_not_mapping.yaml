# expect: grains: Input should be a valid dictionary
grains: 12
