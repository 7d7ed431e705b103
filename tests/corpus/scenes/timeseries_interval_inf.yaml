# expect: time.timeseries_interval: must be finite and within (0, 10000] s (got inf)
grains: {count: 10}
time: {timeseries_interval: .inf}
