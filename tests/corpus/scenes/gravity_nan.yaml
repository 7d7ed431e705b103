# expect: gravity: must be finite and within (0, 100] m/s² (got nan)
grains: {count: 10}
gravity: .nan
