# expect: gravity: must be a number within (0, 100] m/s², not a boolean (got True)
grains: {count: 10}
gravity: true
