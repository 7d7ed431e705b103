# expect: time.clog_time: must be finite and within (0, 373.484] s (got 5000)
grains: {count: 10}
contact: {stiffness_factor: 1.0e8}
time: {clog_time: 5000, max_discharge_time: 1}
