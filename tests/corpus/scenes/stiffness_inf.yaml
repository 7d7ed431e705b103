# expect: contact.stiffness_factor: must be finite and within [10, 1e+08] (got inf)
grains: {count: 10}
contact: {stiffness_factor: .inf}
