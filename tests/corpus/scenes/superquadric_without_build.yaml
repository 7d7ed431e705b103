# expect: atom_style superquadric
grains: {count: 10, shape: rod, aspect_ratio: 3, representation: superquadric}
