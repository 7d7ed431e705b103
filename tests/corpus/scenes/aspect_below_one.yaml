# expect: grains.aspect_ratio: must be finite and within [1, 20] (got 0.8)
grains: {count: 10, shape: rod, aspect_ratio: 0.8}
