# expect: key 'count' is given twice in one mapping (line 4)
grains:
  count: 10
  count: 2000
