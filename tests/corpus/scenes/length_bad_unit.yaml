# expect: is not a length
grains: {count: 10}
silo: {diameter: 12 cubits}
