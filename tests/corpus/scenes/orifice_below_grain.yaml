# expect: silo.orifice_diameter: must be > the grain diameter
grains: {count: 10}
silo: {diameter: 0.05, orifice_diameter: 0.001}
