# expect: silo.height: 
grains: {shape: rod, aspect_ratio: 20, fill_height: 32 m}
silo: {diameter: 3 L, orifice_diameter: 1.5 L}
