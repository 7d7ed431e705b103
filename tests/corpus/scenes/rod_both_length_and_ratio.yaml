# expect: exactly one of 'length' (tip to tip) or 'aspect_ratio'
grains: {count: 10, shape: rod, aspect_ratio: 3, length: 0.007}
