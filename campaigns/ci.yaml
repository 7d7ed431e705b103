# CI campaign: ci-spheres (k = 2e4, fewer grains) with 2 orifices × 2 repeats = 4 tiny LIGGGHTS runs,
# ≈ 10 s each → well under a minute on 2 cores. Used by tests/campaign (engine-marked end-to-end test).
# Estimate (silowf.cost.estimate, measured LIGGGHTS throughput): ≈ 2e7 grain-steps in all, ≈ 7 s of
# engine time (per-run start-up and post-processing add a few seconds each).
name: ci
base: scenes/ci-spheres.yaml
set:
  grains.count: 200
grid:
  silo.orifice_diameter: ["4.5 d*", "5 d*"]
repeats: 2
ranks_per_run: 1
executor:
  kind: local
  wall_time_limit_s: 300
  hang_timeout_s: 120
