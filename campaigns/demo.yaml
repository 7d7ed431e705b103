# demo: spheres vs rods (L/d = 3) through two orifices in the demo silo (14 d*), 800 grains, k = 2e4:
# 4 runs, one repeat each. Estimate (silowf.cost.estimate): ≈ 4e8 grain-steps, ≈ 3–4 min of engine time
# on 2 cores (2 runs at a time), plus ≈ 10 s start-up/post-processing per run.
#   silowf campaign run campaigns/demo.yaml && silowf campaign report campaigns/demo.yaml
name: demo
base: scenes/demo-rods.yaml
set:
  grains.count: 800
zip:
  grains.shape: [sphere, rod]
  grains.aspect_ratio: [1, 3]
  contact.friction: [0.5, 0.3]
grid:
  silo.orifice_diameter: ["6 d*", "7 d*"]
repeats: 1
executor: {kind: local, hang_timeout_s: 300}
