# expect: seed: Input should be a valid integer (got False)
grains: {count: 10}
seed: false
