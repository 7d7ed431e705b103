# expect: grains.diameter: give it in m or mm
grains: {count: 10, diameter: 1 d*}
