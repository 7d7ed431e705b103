# expect: seed: must be within 1–2147483647
grains: {count: 10}
seed: 0
