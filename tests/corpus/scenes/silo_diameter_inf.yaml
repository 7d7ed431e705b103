# expect: silo.diameter: a length must be finite
grains: {count: 10}
silo: {diameter: .inf}
