# expect: grains.shape: 'cube' is not allowed
grains: {count: 10, shape: cube}
