# CI-sized sphere silo: ~300 glass-like spheres (μ = 0.5) in a silo 9 d* wide, orifice 5 d*.
# Softer than the paper (k = 2e4 instead of 2e5) so the test suite stays fast; see the accuracy–cost study.
name: ci-spheres
engine: liggghts
seed: 1001
silo:
  diameter: 9 d*
  orifice_diameter: 5 d*
grains:
  shape: sphere
  diameter: 2.4 mm
  density: 1120
  count: 300
contact:
  stiffness_factor: 2.0e4
  restitution: 0.9
  friction: 0.5
time:
  dt_fraction: 0.05
  max_settle_time: 1.0
  max_discharge_time: 5.0
  clog_time: 0.5
  timeseries_interval: 0.002
  dump_interval: 0.02
measure: [discharge, basal_force, grains]
