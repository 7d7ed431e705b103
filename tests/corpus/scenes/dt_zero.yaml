# expect: time.dt_fraction: must be within (0,
grains: {count: 10}
time: {dt_fraction: 0}
