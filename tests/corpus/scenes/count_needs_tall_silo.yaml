# expect: silo.height: 2000000 grains are inserted as a loose cloud 1967 m tall; the silo would exceed 1000 m
grains: {shape: rod, aspect_ratio: 20, count: 2000000}
silo: {diameter: 3 L, orifice_diameter: 1.5 L}
