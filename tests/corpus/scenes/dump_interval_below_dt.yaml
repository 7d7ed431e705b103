# expect: time.dump_interval: must be finite and within [3.8889e-06, 8351.35] s (got 1e-09)
grains: {count: 10}
time: {dump_interval: 1.0e-9}
