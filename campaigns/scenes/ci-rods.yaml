# CI-sized rod silo: 400 multisphere rods L/d = 2 (3 spheres each, μ = 0.3) in a silo 10 d* wide,
# orifice 5 d*. Softer than the paper (k = 2e4 instead of 2e5) so the test suite stays fast.
name: ci-rods
engine: liggghts
seed: 2002
silo:
  diameter: 10 d*
  orifice_diameter: 5 d*
grains:
  shape: rod
  diameter: 2.4 mm
  aspect_ratio: 2
  density: 1120
  representation: multisphere
  spheres_per_rod: 3
  count: 400
contact:
  stiffness_factor: 2.0e4
  restitution: 0.9
  friction: 0.3
time:
  dt_fraction: 0.04
  max_settle_time: 1.5
  max_discharge_time: 5.0
  clog_time: 0.4
  timeseries_interval: 0.002
  dump_interval: 0.02
measure: [discharge, basal_force, grains, contacts, wall_contacts]
