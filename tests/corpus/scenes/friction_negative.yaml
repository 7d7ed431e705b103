# expect: contact.friction: must be within 0–2
grains: {count: 10}
contact: {friction: -0.1}
