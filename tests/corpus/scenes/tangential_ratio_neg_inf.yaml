# expect: contact.tangential_stiffness_ratio: must be finite and within (0, 1] (got -inf)
grains: {count: 10}
contact: {tangential_stiffness_ratio: -.inf}
