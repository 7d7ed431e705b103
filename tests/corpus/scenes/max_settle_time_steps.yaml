# expect: time.max_settle_time: must be finite and within (0, 373.484] s (got 9000) — at most 2147483647 steps
grains: {count: 10}
contact: {stiffness_factor: 1.0e8}
time: {max_settle_time: 9000, max_discharge_time: 1}
