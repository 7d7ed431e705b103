# expect: contact.restitution: must be finite and within (0, 1]
grains: {count: 10}
contact: {restitution: 0}
