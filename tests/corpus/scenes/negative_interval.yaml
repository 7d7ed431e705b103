# expect: time.timeseries_interval: must be finite and within (0, 10000] s (got -1)
grains: {count: 10}
time: {timeseries_interval: -1}
