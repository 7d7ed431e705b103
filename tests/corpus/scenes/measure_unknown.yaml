# expect: measure.1: 'temperature' is not allowed
grains: {count: 10}
measure: [discharge, temperature]
