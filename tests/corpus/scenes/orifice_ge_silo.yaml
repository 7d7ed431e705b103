# expect: silo.orifice_diameter: must be < silo.diameter − L
grains: {count: 10}
silo: {diameter: 0.05, orifice_diameter: 0.06}
