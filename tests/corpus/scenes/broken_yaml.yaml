# expect: invalid YAML
grains: {count: 10
silo: [
