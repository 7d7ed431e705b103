# expect: give exactly one of 'count' or 'fill_height'
grains: {count: 10, fill_height: 0.1}
