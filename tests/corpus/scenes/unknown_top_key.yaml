# expect: silos: unknown key; did you mean 'silo'?
grains: {count: 10}
silos: {diameter: 0.1}
