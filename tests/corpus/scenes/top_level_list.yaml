# expect: the top level must be a mapping
- grains
- silo
