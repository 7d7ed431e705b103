# spheres-reference: the study's sphere runs (campaigns/paper-scaled.yaml, then LIGGGHTS) rerun in the reference
# engine (issue #22, item 2), so that spheres and rods share one engine, one contact model (the default
# revision, 3), one opening (the plug removed at once) and one counting rule (a grain is discharged when it
# falls below counter_height − 2 L, L = d for a sphere), and dump grains (fields, stagnant zone, orifice region).
#
# Same silo, fill, stiffness and glass-like friction (μ = 0.5) as the LIGGGHTS sphere sweeps of paper-scaled;
# different on purpose: every run discharges to the residual heap (max_discharge_time 12 s instead of 3 s, so
# that the trend test of trend.csv finds the final transient) and dumps grains and contacts every 0.05 s.
# The sweeps are in order of need: the headline contrast (spheres and L/d = 3 rods at D = 7 d* in the 14 d*
# silo, D_silo/D = 2.0, 4 seeds each), then the other orifices (Beverloo), then the tall fill (basal force).
# The rods-7 sweep is the rods' case III of paper-scaled on this campaign's contact model (paper-scaled's rod runs
# used revision 2).
#
# Estimate: silowf campaign run campaigns/spheres-reference.yaml --dry-run (the reference engine's model of
# silowf.cost, per grain kind; 2026-12-20: 9.7e9 grain-steps, ≈ 3.2 CPU-h for all 22 runs). Measured on a 2-core
# machine loaded to 3–17: spheres-7 267–298 CPU-s per run (0.9–1.1 µs per sphere-step), rods-7 527–2 175 s wall
# per run (1.4–1.6 µs per rod-step).
# Resumable: run it again to finish; one run at a time: --max-parallel 1.
name: spheres-reference
base:
  engine: reference
  seed: 2022
  silo: {diameter: 14 d*, orifice_diameter: 7 d*}
  grains: {shape: sphere, diameter: 2.4 mm, density: 1120, fill_height: 1.2 D_silo}
  contact: {stiffness_factor: 2.0e4, restitution: 0.9, friction: 0.5}
  time: {dt_fraction: 0.05, max_settle_time: 2.0, max_discharge_time: 12.0, clog_time: 0.5,
         timeseries_interval: 0.002, dump_interval: 0.05}
  measure: [discharge, basal_force, grains, contacts]
sweeps:
  - name: spheres-7                    # the headline case: D_silo/D = 2.0
    seeds: [2022, 2023, 2024, 2025]
  - name: rods-7                       # paper-scaled's rods-narrow at 7 d* (case III), this contact model
    set: {grains.shape: rod, grains.aspect_ratio: 3, grains.representation: exact, contact.friction: 0.3}
    seeds: [2022, 2023, 2024, 2025, 2026, 2027, 2028, 2029, 2030, 2031]   # 4 seeds left the verdict undetermined
  - name: spheres                      # Beverloo over the other orifices
    grid:
      silo.orifice_diameter: ["4 d*", "5 d*", "6 d*"]
    repeats: 2
  - name: tall                         # Janssen screening: a 3x taller fill, 2 s of discharge
    set: {grains.fill_height: 3.6 D_silo, time.max_discharge_time: 2.0}
    repeats: 2
ranks_per_run: 1
executor: {kind: local, hang_timeout_s: 600}
