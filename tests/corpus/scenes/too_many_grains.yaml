# expect: grains.count: must be within 1–2000000
grains: {count: 5000000}
