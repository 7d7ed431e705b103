"""Energy drift of a closed elastic box of exact rods (reference engine), per kn and dt of the study."""

from __future__ import annotations

import csv
import math
import time
from pathlib import Path

import numpy as np

from ..resolved import ResolvedScene
from .config import StudyConfig
from .points import Point, base_for

def energy_drift(resolved: ResolvedScene, t_sim: float, n_rods: int, seed: int) -> tuple[float, float]:
    """|ΔE|/E0 of a closed elastic box (e_n = 1, μ = 0, no damping) of exact rods with the scene's kn and dt
    over ``t_sim`` simulated seconds (E includes m g z); returns (drift, CPU s)."""
    from ..reference import ReferenceEngine, SiloGeometry, params_from_paper, random_fill

    g = resolved.grains
    d, L = g.diameter_m, g.length_m
    p = params_from_paper(d, L, g.density_kg_m3, k=resolved.contact.stiffness_factor,
                          dt_fraction=resolved.time.dt_s / resolved.time.contact_time_s)
    p = p.replace(gamman_gg=0.0, gamman_gw=0.0, gammat_gg=0.0, gammat_gw=0.0, mu_gg=0.0, mu_gw=0.0)
    R = 5 * d
    X, A = random_fill(n_rods, d, L, R, seed=seed, packing=0.2)
    rng = np.random.default_rng(seed)
    c0 = time.process_time()
    eng = ReferenceEngine(p, X, A, rng.normal(size=X.shape) * 0.05, rng.normal(size=X.shape) * 20,
                          geometry=SiloGeometry(R_silo=R, R_orifice=0.0), check_dt=False)
    E0 = eng.energy()["total"]
    steps = int(round(t_sim / p.dt))
    eng.step(steps)
    return abs(eng.energy()["total"] - E0) / E0, time.process_time() - c0


def drift_table(cfg: StudyConfig, points: list[Point], out: Path) -> dict[str, tuple[float, float]]:
    """Energy drift (mean, std over seeds) per point whose kn/dt differ (exact rods; cached in energy_drift.csv)."""
    from ..scene import resolve, scene_from_dict
    from ..campaign.keys import set_path

    path = out / "energy_drift.csv"
    cache: dict[str, dict] = {}
    if path.is_file():
        with open(path) as fh:
            for row in csv.DictReader(fh):
                cache[row["key"]] = row
    result: dict[str, tuple[float, float]] = {}
    rows = []
    for p in points:
        if p.axis not in ("truth", "dt", "stiffness") or p.group != "L3":
            continue
        data = base_for(cfg, p.group)
        for k, v in p.overrides.items():
            set_path(data, tuple(k.split(".")), v)
        r = resolve(scene_from_dict(data))
        key = f"k={r.contact.stiffness_factor:g} dt/tc={r.time.dt_s / r.time.contact_time_s:.4g}"
        if key in cache:
            row = cache[key]
        else:
            vals = [energy_drift(r, cfg.drift_time_s, cfg.drift_rods, seed=1 + s) for s in range(cfg.drift_seeds)]
            row = {"key": key, "stiffness_factor": r.contact.stiffness_factor,
                   "dt_over_tc": r.time.dt_s / r.time.contact_time_s,
                   "drift_mean": float(np.mean([v[0] for v in vals])),
                   "drift_std": float(np.std([v[0] for v in vals], ddof=1)) if len(vals) > 1 else math.nan,
                   "cpu_s": float(np.sum([v[1] for v in vals])), "t_sim_s": cfg.drift_time_s,
                   "rods": cfg.drift_rods, "seeds": cfg.drift_seeds}
            cache[key] = row
        result[p.label] = (float(row["drift_mean"]), float(row["drift_std"]))
        rows.append(row)
    if cache:
        with open(path, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(next(iter(cache.values())).keys()))
            w.writeheader()
            w.writerows(cache.values())
    return result
