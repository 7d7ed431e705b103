# CI-sized rod silo: ~250 multisphere rods L/d = 3 (3 spheres each, μ = 0.3) in a silo 12 d* wide,
# orifice 6 d*. Softer than the paper (k = 2e4 instead of 2e5) so the test suite stays fast.
name: ci-rods
engine: liggghts
seed: 2002
silo:
  diameter: 12 d*
  orifice_diameter: 6 d*
grains:
  shape: rod
  diameter: 2.4 mm
  aspect_ratio: 3
  density: 1120
  representation: multisphere
  spheres_per_rod: 3
  count: 250
contact:
  stiffness_factor: 2.0e4
  restitution: 0.9
  friction: 0.3
time:
  dt_fraction: 0.04
  max_settle_time: 1.5
  max_discharge_time: 5.0
  clog_time: 0.5
  timeseries_interval: 0.002
  dump_interval: 0.02
measure: [discharge, basal_force, grains, contacts, wall_contacts]
