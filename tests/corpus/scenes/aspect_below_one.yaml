# expect: grains.length: L/d must be ≥ 1
grains: {count: 10, shape: rod, aspect_ratio: 0.8}
