# expect: grains.diameter: must be finite and within [1e-06, 1000] m
grains: {count: 10, diameter: -0.002}
