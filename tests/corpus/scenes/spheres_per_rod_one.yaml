# expect: grains.spheres_per_rod: must be within 2–64
grains: {count: 10, shape: rod, aspect_ratio: 3, spheres_per_rod: 1}
