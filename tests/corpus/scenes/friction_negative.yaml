# expect: contact.friction: must be finite and within [0, 2]
grains: {count: 10}
contact: {friction: -0.1}
