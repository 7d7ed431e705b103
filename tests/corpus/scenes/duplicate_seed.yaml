# expect: key 'seed' is given twice in one mapping (line 4)
seed: 7
grains: {count: 10}
seed: 8
