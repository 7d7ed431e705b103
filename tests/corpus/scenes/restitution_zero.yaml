# expect: contact.restitution: must be within (0, 1]
grains: {count: 10}
contact: {restitution: 0}
