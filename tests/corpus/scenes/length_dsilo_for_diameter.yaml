# expect: silo.diameter: unit D_silo is only for heights
grains: {count: 10}
silo: {diameter: 2 D_silo}
