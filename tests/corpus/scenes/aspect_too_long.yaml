# expect: grains.aspect_ratio: must be finite and within [1, 20] (got 25)
grains: {count: 10, shape: rod, aspect_ratio: 25}
