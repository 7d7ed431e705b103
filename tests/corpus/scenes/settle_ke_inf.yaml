# expect: time.settle_ke_per_grain: must be finite and within (0, 1000] (got inf)
grains: {count: 10}
time: {settle_ke_per_grain: .inf}
