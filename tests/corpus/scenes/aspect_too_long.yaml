# expect: grains.length: L/d must be ≤ 20
grains: {count: 10, shape: rod, aspect_ratio: 25}
