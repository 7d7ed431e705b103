# expect: time.max_discharge_time: must be finite and within (0, 10000] s (got inf)
grains: {count: 10}
time: {max_discharge_time: .inf}
