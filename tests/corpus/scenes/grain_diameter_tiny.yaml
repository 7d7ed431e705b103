# expect: grains.diameter: must be finite and within [1e-06, 1000] m (got 1e-300 m)
grains: {count: 10, diameter: 1.0e-300}
