# expect: grains.representation: 'exact' spherocylinders run only with engine 'reference'
grains: {count: 10, shape: rod, aspect_ratio: 3, representation: exact}
