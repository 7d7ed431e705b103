# expect: grains.aspect_ratio: must be finite and within [1, 20] (got nan)
grains: {count: 10, shape: rod, aspect_ratio: .nan}
