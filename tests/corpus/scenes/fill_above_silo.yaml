# expect: silo.height: the fill
grains: {fill_height: 0.5}
silo: {height: 0.2}
