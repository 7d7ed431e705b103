# expect: contact.restitution: must be finite and within (0, 1] (got nan)
grains: {count: 10}
contact: {restitution: .nan}
