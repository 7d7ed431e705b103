# paper: the full DEM study of Pongó et al., New J. Phys. 24 (2022) 103036, section 3, at the paper's size.
#   silos D_silo = 144 mm (and the 1.4× wider 204 mm), fill ≈ 775 mm (paper: 750–800 mm), d = 2.4 mm,
#   spheres (glass, μ = 0.5) and spherocylinders L/d = 2, 3, 4.5, 6.1 (plastic, μ = 0.3), ρ = 1120 kg/m³,
#   kn = 2e5 m_p g / d (the paper's stiffness), kt = 2/7 kn, e_n = 0.9; D/d* = 8 … 22;
#   4 repeats for L/d ≤ 3 and 8 for L/d ≥ 4.5 (as behind the paper's figure 5).
# Rods are multisphere chains with spheres every d/2 along the axis (3, 5, 8, 11 spheres) — LIGGGHTS-PUBLIC's
# Debian build has no superquadrics; see docs/campaigns.md and the accuracy study for what that costs.
#
# Cost (silowf.cost.estimate from measured LIGGGHTS throughput; details in campaigns/paper.cost.md):
#   304 runs in 52 cases, 1.0e5–1.05e6 grains each, ≈ 4.4e14 grain-steps, ≈ 8.1e4 core-hours at 1 rank per
#   run (≈ 1.1e5 at 2 ranks: measured 2-rank efficiency 65–84 %). Not for this machine: on a cluster, e.g.
#     silowf campaign run campaigns/paper.yaml --executor dask --dry-run    # writes the SLURM job script
#     silowf campaign run campaigns/paper.yaml --executor dask               # submits `jobs` batch jobs
name: paper
base:
  engine: liggghts
  seed: 103036
  silo: {diameter: 144 mm, orifice_diameter: 12 d*}
  grains: {shape: sphere, diameter: 2.4 mm, density: 1120, fill_height: 775 mm}
  contact: {stiffness_factor: 2.0e5, restitution: 0.9, friction: 0.5, tangential_stiffness_ratio: 0.2857142857142857}
  time: {dt_fraction: 0.05, max_settle_time: 5.0, max_discharge_time: 150.0, clog_time: 2.0,
         timeseries_interval: 0.005, dump_interval: 0.5}
  measure: [discharge, basal_force, grains, contacts, wall_contacts]
sweeps:
  - name: D144
    zip:                              # (YAML aliases are refused: each block lists its shapes)
      grains.shape: [sphere, rod, rod, rod, rod]
      grains.aspect_ratio: [1, 2, 3, 4.5, 6.1]
      grains.spheres_per_rod: [5, 3, 5, 8, 11]      # ignored for spheres
      contact.friction: [0.5, 0.3, 0.3, 0.3, 0.3]
    grid:
      silo.orifice_diameter: ["8 d*", "10 d*", "12 d*", "14 d*", "16 d*", "18 d*", "20 d*", "22 d*"]
  - name: D204
    set: {silo.diameter: 204 mm}
    zip:
      grains.shape: [rod, rod, rod]
      grains.aspect_ratio: [3, 4.5, 6.1]
      grains.spheres_per_rod: [5, 8, 11]
      contact.friction: [0.3, 0.3, 0.3]
    grid:
      silo.orifice_diameter: ["10 d*", "13 d*", "16 d*", "20 d*"]
repeats: 4
overrides:
  - where: {grains.aspect_ratio: 4.5}
    repeats: 8
  - where: {grains.aspect_ratio: 6.1}
    repeats: 8
ranks_per_run: 8
executor: {kind: dask, hang_timeout_s: 1800}
cluster:
  kind: slurm
  cores: 32              # one batch job: 4 Dask workers × 8 cores → 4 runs of 8 MPI ranks at a time
  processes: 4
  memory: 96GB
  walltime: "48:00:00"
  queue: compute
  python: python3        # the venv activated in the prologue
  jobs: 8
  job_script_prologue:
    - module load openmpi
    - source $HOME/silowf/.venv/bin/activate
