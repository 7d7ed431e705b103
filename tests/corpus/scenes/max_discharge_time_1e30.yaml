# expect: time.max_discharge_time: must be finite and within (0, 10000] s (got 1e+30)
grains: {count: 10}
time: {max_discharge_time: 1.0e30}
