# expect: silo.diameter: must be finite and within [1e-06, 1000] m (got 0 m)
grains: {count: 10}
silo: {diameter: 0}
