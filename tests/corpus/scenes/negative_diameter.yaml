# expect: grains.diameter: must be > 0 m
grains: {count: 10, diameter: -0.002}
