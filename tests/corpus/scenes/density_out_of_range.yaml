# expect: grains.density: must be finite and within [100, 20000] kg/m³
grains: {count: 10, density: 5}
