# paper: the full DEM study of Pongó et al., New J. Phys. 24 (2022) 103036, section 3, at the paper's size, on
# silowf's own best model: exact spherocylinders in the reference engine (the accuracy study's truth and its
# cheapest rod representation, docs/accuracy.md), its default contact-model revision (3: the paper's whole
# tangential force capped at μ|F_n|), spheres in the same engine with the same opening and counting.
#   silos D_silo = 144 mm (and the 1.4× wider 204 mm), fill ≈ 775 mm (paper: 750–800 mm); rods d = 2.4 mm
#   (the paper's nylon lines), L/d = 2, 3, 4.5, 6.1, μ = 0.3; glass beads d = 4 mm, μ = 0.5 (the paper's text
#   gives no bead size; why 4 mm: campaigns/paper.cost.md); ρ = 1120 kg/m³, kn = 2e5 m_p g / d (the paper's),
#   kt = 2/7 kn, e_n = 0.9; D/d* = 8 … 22; 4 repeats for L/d ≤ 3 and 8 for L/d ≥ 4.5 (the paper's figure 5).
# One thread per run: 2 threads bought no wall time in benchmarks/results/reference_speed.csv, and 304
# independent runs fill any allocation one core each.
#
# Cost: silowf campaign run campaigns/paper.yaml --dry-run (the reference model, calibrated on this study's
# runs; per case and what a cluster needs: campaigns/paper.cost.md). Not for a 2-core machine; on a cluster:
#   silowf campaign run campaigns/paper.yaml --executor dask --dry-run    # writes the SLURM job script
#   silowf campaign run campaigns/paper.yaml --executor dask               # submits `jobs` batch jobs
#   silowf campaign submit campaigns/paper.yaml --slurm-array              # or a plain SLURM job array
name: paper
base:
  engine: reference
  seed: 103036
  silo: {diameter: 144 mm, orifice_diameter: 12 d*}
  grains: {shape: rod, aspect_ratio: 3, representation: exact, diameter: 2.4 mm, density: 1120,
           fill_height: 775 mm}
  contact: {stiffness_factor: 2.0e5, restitution: 0.9, friction: 0.3, tangential_stiffness_ratio: 0.2857142857142857}
  time: {dt_fraction: 0.05, max_settle_time: 5.0, max_discharge_time: 150.0, clog_time: 2.0,
         timeseries_interval: 0.005, dump_interval: 0.5}
  measure: [discharge, basal_force, grains, contacts, wall_contacts]
sweeps:
  - name: D144
    zip:                              # (YAML aliases are refused: each block lists its shapes)
      grains.shape: [sphere, rod, rod, rod, rod]
      grains.aspect_ratio: [1, 2, 3, 4.5, 6.1]
      grains.diameter: [4 mm, 2.4 mm, 2.4 mm, 2.4 mm, 2.4 mm]
      contact.friction: [0.5, 0.3, 0.3, 0.3, 0.3]
    grid:
      silo.orifice_diameter: ["8 d*", "10 d*", "12 d*", "14 d*", "16 d*", "18 d*", "20 d*", "22 d*"]
  - name: D204
    set: {silo.diameter: 204 mm}
    zip:
      grains.aspect_ratio: [3, 4.5, 6.1]
    grid:
      silo.orifice_diameter: ["10 d*", "13 d*", "16 d*", "20 d*"]
repeats: 4
overrides:
  - where: {grains.aspect_ratio: 4.5}
    repeats: 8
  - where: {grains.aspect_ratio: 6.1}
    repeats: 8
ranks_per_run: 1
executor: {kind: dask, hang_timeout_s: 1800}
cluster:
  kind: slurm
  cores: 32               # one batch job: 4 Dask workers × 8 cores → 32 runs of 1 thread at a time
  processes: 4
  memory: 96GB
  walltime: "7-00:00:00"   # the longest queue of many clusters; it holds 124 of the 304 runs (paper.cost.md)
  queue: compute
  python: python3          # the venv activated in the prologue
  jobs: 8
  job_script_prologue:
    - source $HOME/silowf/.venv/bin/activate
