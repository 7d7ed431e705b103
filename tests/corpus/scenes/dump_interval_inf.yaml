# expect: time.dump_interval: must be finite and within (0, 10000] s (got inf)
grains: {count: 10}
time: {dump_interval: .inf}
