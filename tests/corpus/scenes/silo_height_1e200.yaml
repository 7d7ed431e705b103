# expect: silo.height: must be finite and within [1e-06, 1000] m (got 1e+200 m)
grains: {count: 10}
silo: {height: 1.0e200}
