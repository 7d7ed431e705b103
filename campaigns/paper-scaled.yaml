# paper-scaled: a scaled-down version of the paper's DEM study (Pongó et al., NJP 24 (2022) 103036) that
# finishes on this 2-core machine in about an hour.
#
# What is kept: the dimensionless groups that decide the regime — grain shape L/d (spheres, 3, 6.1), orifice
# size in units of d* and the silo-to-orifice ratio D_silo/D (paper: 1.3–5.5; here 1.85–2.7), a narrow and
# a 1.4× wider silo (the paper's case IV), glass-like spheres (μ = 0.5) and plastic rods (μ = 0.3), e_n = 0.9,
# 2 repeats per case. What is scaled down: the silo (12 d* instead of ≈ 30–60 d*), the fill (1.2 D_silo
# instead of ≈ 5.5 D_silo; the initial flow rate then comes from the discharge module's time-window rule, not
# the 5 > m/m_Dsilo > 4 band), the orifices (D/d* = 4.5–6.5 instead of 11–22), stiffness (k = 2e4, not 2e5:
# dt 3.2× larger) and the rod resolution (3 / 7 glued spheres for L/d = 3 / 6.1). Results are qualitative.
#
# Estimate (silowf.cost.estimate, measured LIGGGHTS throughput, 1 rank per run, 2 runs at a time):
#   19 runs, 1 550–1 850 grains each (3 700 in the wide silo), 4.0e9 grain-steps in all, ≈ 3 400 CPU-s
#   (0.95 CPU-h) of engine time → ≈ 28 min wall on 2 idle cores by the model. Measured on this machine
#   (calibration runs of two of these cases): the engine needs ≈ 1.4× (spheres) to ≈ 2× (rods) the model's
#   CPU time (longer settling, the residual heap after the discharge), plus ≈ 10 s per run of start-up and
#   post-processing → expect ≈ 45–60 min on 2 idle cores. Longest run: the wide silo (≈ 11 min by the model).
#   Check with: silowf campaign run campaigns/paper-scaled.yaml --dry-run
name: paper-scaled
base:
  engine: liggghts
  seed: 2022
  silo: {diameter: 12 d*, orifice_diameter: 5.5 d*}
  grains: {shape: sphere, diameter: 2.4 mm, density: 1120, fill_height: 1.2 D_silo}
  contact: {stiffness_factor: 2.0e4, restitution: 0.9, friction: 0.5}
  time: {dt_fraction: 0.05, max_settle_time: 2.0, max_discharge_time: 8.0, clog_time: 0.5,
         timeseries_interval: 0.002, dump_interval: 0.02}
  measure: [discharge, basal_force, grains]
sweeps:
  - name: narrow
    zip:
      grains.shape: [sphere, rod, rod]
      grains.aspect_ratio: [1, 3, 6.1]
      grains.spheres_per_rod: [5, 3, 7]       # ignored for spheres
      contact.friction: [0.5, 0.3, 0.3]
    grid:
      silo.orifice_diameter: ["4.5 d*", "5.5 d*", "6.5 d*"]
    repeats: 2
  - name: wide                                # the paper's case IV: long rods, large orifice, 1.4× wider silo
    set: {silo.diameter: 17 d*, grains.fill_height: 1.0 D_silo, grains.shape: rod, grains.aspect_ratio: 6.1,
          grains.spheres_per_rod: 7, contact.friction: 0.3, silo.orifice_diameter: 6.5 d*}
    repeats: 1
ranks_per_run: 1
executor: {kind: local, hang_timeout_s: 600}
