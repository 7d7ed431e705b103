# expect: measure: must include 'discharge'
grains: {count: 10}
measure: [grains]
