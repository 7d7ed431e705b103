# spheres-reference-validation: the reference engine's spheres against LIGGGHTS on one small discharge (issue #22,
# item 2b; docs/reference.md, "Spheres"). 1 500 glass-like spheres (μ = 0.5, k = 2·10⁴, e_n = 0.9) in a 12 d*
# silo through a 6 d* orifice, 4 seeds per engine, the same scene but for the engine. Each engine keeps its own
# opening (LIGGGHTS moves the plug away at 4 m/s, the reference engine removes it at once) and counting plane.
#
# The test, stated before the runs: per run the flow rate (grains/s) while the discharged count goes from 20 % to
# 70 % of the grains (away from both transients; silowf.reference.validation.band_flow_rate); per engine the mean
# over the seeds with a Student-t 95 % interval; the difference reference − LIGGGHTS with its Welch 95 % interval.
# The engines agree when that interval of the relative difference lies within ±10 % (the trend test's band,
# silowf.campaign.trend.TREND_BAND); they differ when it excludes 0.
name: spheres-reference-validation
base:
  engine: liggghts
  seed: 3001
  silo: {diameter: 12 d*, orifice_diameter: 6 d*}
  grains: {shape: sphere, diameter: 2.4 mm, density: 1120, count: 1500}
  contact: {stiffness_factor: 2.0e4, restitution: 0.9, friction: 0.5}
  time: {dt_fraction: 0.05, max_settle_time: 2.0, max_discharge_time: 6.0, clog_time: 0.5,
         timeseries_interval: 0.002, dump_interval: 0.05}
  measure: [discharge, basal_force]
sweeps:                                # one sweep per engine (each can be run on its own with --sweep)
  - name: liggghts
    seeds: [3001, 3002, 3003, 3004]
  - name: reference
    set: {engine: reference}
    seeds: [3001, 3002, 3003, 3004]
ranks_per_run: 1
executor: {kind: local, hang_timeout_s: 600}
