# expect: contact.wall_friction: must be finite and within [0, 2] (got inf)
grains: {count: 10}
contact: {wall_friction: .inf}
