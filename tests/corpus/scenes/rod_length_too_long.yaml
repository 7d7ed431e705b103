# expect: grains.length: L/d must be finite and within [1, 20] (got 25)
grains: {count: 10, shape: rod, length: 25 d}
