# expect: silo.orifice_diameter: a length must be finite
grains: {count: 10}
silo: {orifice_diameter: 1e400 mm}
