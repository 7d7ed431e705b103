# expect: contact.friction: must be a number within [0, 2], not a boolean (got True)
grains: {count: 10}
contact: {friction: yes}
