# expect: engine: 'fluent' is not allowed
grains: {count: 10}
engine: fluent
