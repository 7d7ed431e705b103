# expect: grains.fill_height: must be finite and within [1e-06, 1000] m (got 1.44e+08 m = 1e+09 D_silo)
grains: {fill_height: "1e9 D_silo"}
