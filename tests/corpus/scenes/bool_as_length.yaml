# expect: a length must be a number
grains: {count: 10}
silo: {diameter: true}
