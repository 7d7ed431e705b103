# paper-scaled: the paper's study (Pongó et al., New J. Phys. 24 (2022) 103036) scaled down to what this
# 2-core machine runs in about eight and a half hours (docs/results.md has the results and the reasoning).
#
# Kept: the dimensionless groups that decide the regime — D_silo/D (paper 1.3–5.5; here 2.0–2.8 for rods),
# a narrow and a 1.4× wider silo (the paper's case IV), glass-like spheres (μ = 0.5), plastic rods (μ = 0.3),
# e_n = 0.9, 4 seeds per narrow-silo rod case. Scaled down: the silo (14 d*, 22 d* for L/d = 6.1, instead of 29–44 d*), the fill
# (1.2 D_silo instead of ≈ 5.5 D_silo; a 3.6 D_silo "tall" fill for 2 s of discharge), the orifices
# (D/d* = 4–7, and 11 for L/d = 6.1, instead of 11–22), the stiffness (k = 2·10⁴ instead of 2·10⁵: dt 3.2× larger; the accuracy–cost
# study, docs/accuracy.md, finds no significant change of the flow rate from 2·10⁴ to 2·10⁵ at this size) and
# the shapes: rods L/d = 2, 3, 4.5, 6.1 as exact spherocylinders (reference engine, contact model 2: the study's
# truth, and cheaper per rod-step than any multisphere chain).
# L/d = 6.1 flows only at the paper's own orifice size, D/d* = 11 (it clogs at D/d* <= 7): the rods-L6.1 sweep
# keeps D_silo/D = 2.0 with a 22 d* silo (9 545 rods per run, 28–33 min each here); rods-L6.1-2Dsilo fills it
# to 2.0 D_silo (15 908 rods, 84–85 min CPU each here); rods-L4.5-2Dsilo puts L/d = 4.5 in the same silo, orifice
# and fill (16 930 rods, 59–64 min CPU each here). rods-wide-2Dsilo fills the wide silo (case IV) to 2.0 of its
# own diameter (12 650 rods, 66–70 min CPU each here).
#
# Estimate (silowf.cost.estimate): 54 runs, 2 460–16 930 grains, ≈ 11.5 CPU-h by the LIGGGHTS model
# (measured: the 40 runs of 2026-12-13 ≈ 2 h wall on 2 cores; the 6 runs of rods-wide-1.2Dsilo and rods-L6.1,
# 2026-12-17, 23–33 min each, 2.7 CPU-h, ≈ 1.4 h wall on 2 cores; the 2 runs of rods-L6.1-2Dsilo, 2026-12-17,
# 2.8 CPU-h, ≈ 1.6 h wall on 2 cores; the 2 runs of rods-L4.5-2Dsilo, 2026-12-17, 2.1 CPU-h, 69 min wall on 2
# cores; the 4 runs of rods-wide-2Dsilo, 2026-12-17, 4.5 CPU-h, 68 + 78 min wall on 2 cores). Check with:
#   silowf campaign run campaigns/paper-scaled.yaml --dry-run
# One sweep at a time: silowf campaign run campaigns/paper-scaled.yaml --sweep rods-L6.1 (the others untouched).
# Figures: silowf campaign report campaigns/paper-scaled.yaml (flow curves, rates vs D, regime maps, flow trend,
# Beverloo, basal force, packing, stagnant zone, orifice region); fields of the rod runs: silowf fields RUN_DIR.
name: paper-scaled
base:
  engine: reference
  seed: 2022
  silo: {diameter: 14 d*, orifice_diameter: 7 d*}
  grains: {shape: rod, aspect_ratio: 3, representation: exact, diameter: 2.4 mm, density: 1120,
           fill_height: 1.2 D_silo}
  contact: {stiffness_factor: 2.0e4, restitution: 0.9, friction: 0.3}
  time: {dt_fraction: 0.05, max_settle_time: 2.0, max_discharge_time: 12.0, clog_time: 0.5,
         timeseries_interval: 0.002, dump_interval: 0.05}
  measure: [discharge, basal_force, grains, contacts]
sweeps:
  - name: spheres                      # Beverloo over four orifices; steady flow only (3 s of discharge)
    set: {engine: liggghts, grains.shape: sphere, grains.aspect_ratio: null, grains.representation: multisphere,
          contact.friction: 0.5, time.max_discharge_time: 3.0, measure: [discharge, basal_force]}
    grid:
      silo.orifice_diameter: ["4 d*", "5 d*", "6 d*", "7 d*"]
    repeats: 2
  - name: spheres                      # two more seeds at the orifice where the L/d = 2 rods are compared
    set: {engine: liggghts, grains.shape: sphere, grains.aspect_ratio: null, grains.representation: multisphere,
          contact.friction: 0.5, time.max_discharge_time: 3.0, measure: [discharge, basal_force],
          silo.orifice_diameter: "7 d*"}
    seeds: [2024, 2025]
  - name: rods-narrow                  # D_silo/D = 2.55 and 2.0
    grid:
      silo.orifice_diameter: ["5.5 d*", "7 d*"]
    repeats: 2
  - name: rods-narrow                  # two more seeds: the L/d = 3 trend needs 4 per case
    grid:
      silo.orifice_diameter: ["5.5 d*", "7 d*"]
    seeds: [2024, 2025]
  - name: rods-L2                      # shorter rods at the large orifice, D_silo/D = 2.0
    set: {grains.aspect_ratio: 2}
    repeats: 4
  - name: rods-L4.5                    # longer rods at the large orifice (D/d* = 7 flows for L/d = 4.5;
    set: {grains.aspect_ratio: 4.5}    # L/d = 6.1 clogs there)
    repeats: 4
  - name: rods-wide                    # case IV: the 1.4× wider silo, same fill height, D_silo/D = 2.8
    set: {silo.diameter: 19.6 d*, grains.fill_height: 16.8 d*}
    repeats: 2
  - name: rods-wide-1.2Dsilo           # case IV at the narrow silo's fill in units of its own diameter
    set: {silo.diameter: 19.6 d*}      # (1.2 D_silo): the same m/m_Dsilo bands as the narrow silo's late/early
    seeds: [2022, 2023, 2024, 2025]
  - name: rods-wide-2Dsilo             # case IV filled to 2.0 of its own diameter: the constant flow over more of
    set: {silo.diameter: 19.6 d*, grains.fill_height: 2.0 D_silo}   # the discharge than the 1.2 D_silo fill's
    seeds: [2022, 2023, 2024, 2025]
  - name: rods-L6.1                    # the paper's own shape at D/d* = 11 (its smallest), D_silo/D = 2.0
    set: {grains.aspect_ratio: 6.1, silo.diameter: 22 d*, silo.orifice_diameter: 11 d*}
    repeats: 2
  - name: rods-L6.1-2Dsilo             # L/d = 6.1 filled to 2.0 D_silo: room for the late part past its slow start
    set: {grains.aspect_ratio: 6.1, silo.diameter: 22 d*, silo.orifice_diameter: 11 d*, grains.fill_height: 2.0 D_silo}
    seeds: [2022, 2023]
  - name: rods-L4.5-2Dsilo             # L/d = 4.5 at the paper's orifice size in the same silo and fill as L/d = 6.1
    set: {grains.aspect_ratio: 4.5, silo.diameter: 22 d*, silo.orifice_diameter: 11 d*, grains.fill_height: 2.0 D_silo}
    seeds: [2022, 2023]
  - name: tall                         # Janssen screening of the basal force: a 3x taller fill, 2 s of discharge
    set: {grains.fill_height: 3.6 D_silo, time.max_discharge_time: 2.0, measure: [discharge, basal_force]}
    cases:
      - {engine: liggghts, grains.shape: sphere, grains.aspect_ratio: null, grains.representation: multisphere,
         contact.friction: 0.5}
      - {grains.aspect_ratio: 3}
    repeats: 2
  - name: packing                      # settled packing fraction against L/d: settle, open, stop after 0.05 s
    set: {time.max_discharge_time: 0.05, measure: [discharge, grains]}
    cases:
      - {engine: liggghts, grains.shape: sphere, grains.aspect_ratio: null, grains.representation: multisphere,
         contact.friction: 0.5}
      - {grains.aspect_ratio: 2}
      - {grains.aspect_ratio: 4.5}
      - {grains.aspect_ratio: 6.1}
    repeats: 2
ranks_per_run: 1
executor: {kind: local, hang_timeout_s: 600}
