# expect: grains.length / grains.aspect_ratio: only for shape 'rod'
grains: {count: 10, shape: sphere, length: 0.005}
