# expect: grains.density: must be finite and within [100, 20000] kg/m³ (got inf)
grains: {count: 10, density: .inf}
