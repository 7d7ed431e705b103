# expect: contact.stiffness_factor: must be within 10–1e8
grains: {count: 10}
contact: {stiffness_factor: 1}
