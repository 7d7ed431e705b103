# expect: gravity: must be finite and within (0, 100] m/s² (got 1e+200)
grains: {count: 10}
gravity: 1.0e200
