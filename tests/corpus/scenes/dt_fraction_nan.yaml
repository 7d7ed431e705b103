# expect: time.dt_fraction: must be finite and within (0, 0.1] (got nan)
grains: {count: 10}
time: {dt_fraction: .nan}
