# expect: grains.fill_height: 100 m holds ≈ 1.35e+08 grains; at most 2000000 grains
grains: {fill_height: 100 m}
