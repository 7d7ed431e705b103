# The README's main job: ~1500 multisphere rods (L/d = 3, 3 spheres each, μ = 0.3) discharging from a
# scaled narrow silo, D_silo = 14 d*, orifice D = 7 d* (D_silo/D = 2). About 4 minutes on 2 idle cores (silowf run prints its estimate).
# Softer contacts than the paper (k = 2e4, not 2e5) to keep it short: see the accuracy–cost study.
name: demo-rods
engine: liggghts
seed: 4242
silo:
  diameter: 14 d*
  orifice_diameter: 7 d*
grains:
  shape: rod
  diameter: 2.4 mm
  aspect_ratio: 3
  density: 1120
  representation: multisphere
  spheres_per_rod: 3
  count: 1500
contact:
  stiffness_factor: 2.0e4
  restitution: 0.9
  friction: 0.3
time:
  dt_fraction: 0.05
  max_settle_time: 2.0
  max_discharge_time: 6.0
  clog_time: 0.5
  timeseries_interval: 0.002
  dump_interval: 0.02
measure: [discharge, basal_force, grains, contacts, wall_contacts]
