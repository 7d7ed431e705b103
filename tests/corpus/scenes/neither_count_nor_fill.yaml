# expect: give exactly one of 'count' or 'fill_height'
grains: {shape: sphere}
