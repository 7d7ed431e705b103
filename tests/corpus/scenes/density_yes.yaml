# expect: grains.density: must be a number within [100, 20000] kg/m³, not a boolean (got True)
grains: {count: 10, density: yes}
