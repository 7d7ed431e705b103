# expect: time.dt_fraction: must be a number within (0, 0.1], not a boolean (got False)
grains: {count: 10}
time: {dt_fraction: false}
