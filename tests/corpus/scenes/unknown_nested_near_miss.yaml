# expect: grains.diamter: unknown key; did you mean 'diameter'?
grains: {count: 10, diamter: 0.002}
