# expect: grains.spheres_per_rod: Input should be a valid integer (got True)
grains: {count: 10, shape: rod, aspect_ratio: 3, spheres_per_rod: true}
