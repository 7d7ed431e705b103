"""Reference spherocylinder engine vs LIGGGHTS multisphere, side by side on one scene (issue #5).

Runs the same rod scene (fill → settle → open → a short discharge) with the reference engine
(1 and 2 threads) and LIGGGHTS multisphere with n spheres per rod (1 and 2 ranks), and prints CPU and
wall microseconds per rod-step and the ratios. Rod-steps are counted from each run's time series
(grains in the box × steps), so settling and discharging are both included.

    .venv/bin/python benchmarks/reference_vs_liggghts.py [--rods 1000] [--spheres 3,5,9] [--quick]
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import numpy as np

from silowf.io import read_timeseries
from silowf.resolved import load_resolved
from silowf.rundir import DUMP_DIR, DUMP_FILES, RESOLVED_NAME
from silowf.runner import run_scene
from silowf.scene import scene_from_dict


def scene(rods: int, n: int, engine: str) -> dict:
    return {"name": "bench", "engine": engine, "seed": 77,
            "silo": {"diameter": "12 d*", "orifice_diameter": "6 d*"},
            "grains": {"shape": "rod", "aspect_ratio": 3, "spheres_per_rod": n, "count": rods},
            "contact": {"stiffness_factor": 2e4},
            "time": {"dt_fraction": 0.04, "max_settle_time": 0.6, "max_discharge_time": 0.15, "clog_time": 0.5},
            "measure": ["discharge"]}


def rod_steps(run_dir: Path) -> float:
    res = load_resolved(run_dir / RESOLVED_NAME)
    ts = read_timeseries(run_dir / DUMP_DIR / DUMP_FILES["timeseries"])
    t = ts["time_s"]
    return float(np.sum(ts["n_atoms"][1:] / res.atoms_per_grain * np.diff(t)) / res.time.dt_s)


def measure(data: dict, ranks: int, out: Path) -> dict:
    s = run_scene(scene_from_dict(data), out, ranks=ranks, show_progress=False)
    steps = rod_steps(out)
    return {"cpu_us": 1e6 * s["cpu_time_s"] / steps, "wall_us": 1e6 * s["wall_time_s"] / steps,
            "rod_steps": steps}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rods", type=int, default=1000)
    ap.add_argument("--spheres", default="3,5,9")
    ap.add_argument("--quick", action="store_true", help="300 rods, n = 3 and 5, one rank/thread")
    a = ap.parse_args()
    rods = 300 if a.quick else a.rods
    ns = [3, 5] if a.quick else [int(x) for x in a.spheres.split(",")]
    parallel = [1] if a.quick else [1, 2]
    print(f"load average before: {os.getloadavg()[0]:.2f}; {rods} rods L/d = 3, k = 2e4, dt = t_c/25")
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for p in parallel:
            rows[("reference", p)] = measure(scene(rods, 3, "reference"), p, Path(tmp) / f"ref{p}")
            for n in ns:
                rows[(f"liggghts n={n}", p)] = measure(scene(rods, n, "liggghts"), p, Path(tmp) / f"l{n}-{p}")
    print(f"{'engine':16s} {'ranks/threads':>13s} {'CPU µs/rod-step':>16s} {'wall µs/rod-step':>17s}")
    for (name, p), r in rows.items():
        print(f"{name:16s} {p:13d} {r['cpu_us']:16.3f} {r['wall_us']:17.3f}")
    for p in parallel:
        ref = rows[("reference", p)]
        for n in ns:
            lig = rows[(f"liggghts n={n}", p)]
            print(f"{p} rank/thread: reference is {lig['cpu_us'] / ref['cpu_us']:.2f}× cheaper (CPU) and "
                  f"{lig['wall_us'] / ref['wall_us']:.2f}× faster (wall) than LIGGGHTS n = {n}")
    if len(parallel) == 2:
        for name in ["reference"] + [f"liggghts n={n}" for n in ns]:
            print(f"{name}: 1 → 2 speed-up {rows[(name, 1)]['wall_us'] / rows[(name, 2)]['wall_us']:.2f}× (wall)")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
