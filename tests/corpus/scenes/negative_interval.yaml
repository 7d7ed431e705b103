# expect: time.timeseries_interval: must be > 0
grains: {count: 10}
time: {timeseries_interval: -1}
