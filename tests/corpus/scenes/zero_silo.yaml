# expect: silo.diameter: must be > 0
grains: {count: 10}
silo: {diameter: 0}
