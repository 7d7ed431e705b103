# expect: contact.restitution: must be a number within (0, 1], not a boolean (got True)
grains: {count: 10}
contact: {restitution: on}
