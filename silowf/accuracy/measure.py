"""What one run of the study measured: its cost, the orifice-region CG means, the contact-force error."""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..resolved import load_resolved
from ..rundir import (ACCURACY_FORCE, ACCURACY_RUSAGE, DUMP_DIR, DUMP_FILES, ORIFICE_CSV, RESOLVED_NAME, TRAJECTORY,
                      accuracy_cg_name, load_summary)


def _dir_bytes(p: Path) -> int:
    return sum(f.stat().st_size for f in p.rglob("*") if f.is_file()) if p.is_dir() else 0


def run_cost(run_dir: Path) -> dict[str, Any]:
    """CPU/wall, simulated time, grain-steps (from the time series), peak RSS, output bytes of one run."""
    from ..io import read_timeseries

    s = load_summary(run_dir)
    res = load_resolved(run_dir / RESOLVED_NAME)
    per = max(1, res.atoms_per_grain)
    dt = float(res.time.dt_s)
    out: dict[str, Any] = {"cpu_s": s.cpu_time_s, "wall_s": s.wall_time_s, "ranks": s.ranks}
    sim = s.simulation_end_s
    grain_steps = math.nan
    tsp = run_dir / DUMP_DIR / DUMP_FILES["timeseries"]
    if tsp.is_file():
        ts = read_timeseries(tsp)
        if len(ts.get("time_s", [])) > 1:
            t = np.concatenate([[0.0], ts["time_s"]])
            n = np.concatenate([[ts["n_atoms"][0]], ts["n_atoms"]]) / per
            grain_steps = float(np.trapezoid(n, t) / dt) if hasattr(np, "trapezoid") else float(np.trapz(n, t) / dt)
            sim = sim or float(ts["time_s"][-1])
    out["simulated_s"] = sim
    out["grain_steps"] = grain_steps
    cpu = out["cpu_s"]
    out["cpu_s_per_sim_s"] = cpu / sim if cpu and sim else math.nan
    out["cpu_us_per_grain_step"] = cpu / grain_steps * 1e6 if cpu and grain_steps and grain_steps > 0 else math.nan
    ru = run_dir / ACCURACY_RUSAGE
    out["maxrss_mib"] = json.loads(ru.read_text())["child_maxrss_kib"] / 1024 if ru.is_file() else math.nan
    traj = run_dir / TRAJECTORY
    out["output_mib"] = (_dir_bytes(run_dir / DUMP_DIR) + (traj.stat().st_size if traj.is_file() else 0)) / 2 ** 20
    return out


def orifice_means(run_dir: Path, w_over_L: float, kernel: str) -> dict[str, float]:
    """⟨φ⟩ and ⟨v_z⟩ of the orifice region over the steady interval, CG with w = w_over_L · L; cached in
    ``RUN_DIR/accuracy_cg_<kernel>_<w>.json`` with the CG's CPU time."""
    cache = run_dir / accuracy_cg_name(kernel, w_over_L)
    if cache.is_file():
        return json.loads(cache.read_text())
    nan = {"orifice_phi": math.nan, "orifice_vz_m_per_s": math.nan, "cg_cpu_s": math.nan}
    if not (run_dir / TRAJECTORY).is_file():
        return nan
    import pandas as pd
    from cg.run_fields import compute_run_fields

    from .. import atomic

    s = load_summary(run_dir)
    L = float(load_resolved(run_dir / RESOLVED_NAME).grains.length_m)
    t_open = s.open_time_s or 0.0
    # the discharge's end (99.5 % out), never the simulation's: a run without one has no steady window
    t_end = s.discharge_end_s if s.discharge_end_s is not None else t_open
    t0, t1 = s.steady_window(t_open, t_end)
    c0 = time.process_time()
    tmp = run_dir / accuracy_cg_name(kernel, w_over_L, ".h5")
    try:
        compute_run_fields(run_dir, out=tmp, width=w_over_L * L, kernel=kernel, times=[(t0, t1)], plot=False)
    except Exception as e:  # noqa: BLE001 - a run with too few frames: no orifice values
        print(f"accuracy: CG of {run_dir} failed: {e}", file=sys.stderr)
        return nan
    cpu = time.process_time() - c0
    orr = pd.read_csv(run_dir / ORIFICE_CSV)
    sel = (orr["time_s"] >= t0) & (orr["time_s"] <= t1)
    if not sel.any():
        sel = orr["time_s"] > orr["time_s"].iloc[0]
    outv = {"orifice_phi": float(orr.loc[sel, "phi"].mean()), "orifice_vz_m_per_s": float(orr.loc[sel, "vz_m_per_s"].mean()),
            "cg_cpu_s": cpu, "window_s": [t0, t1]}
    atomic.write_json(cache, outv)
    for f in (tmp, run_dir / accuracy_cg_name(kernel, w_over_L, ".xdmf")):
        f.unlink(missing_ok=True)
    return outv


def force_error(run_dir: Path) -> dict[str, float]:
    """Same-configuration contact-force error of a multisphere run (``silowf.validate.same_configuration``
    on the settled first frame): median and 95th percentile of |F_ms − F_exact| / m_p g per grain."""
    cache = run_dir / ACCURACY_FORCE
    if cache.is_file():
        return json.loads(cache.read_text())
    nan = {"force_error_median": math.nan, "force_error_p95": math.nan}
    try:
        from ..validate import same_configuration
        r = same_configuration(run_dir)
        outv = {"force_error_median": float(r["force"]["median"]), "force_error_p95": float(r["force"]["p95"])}
    except Exception as e:  # noqa: BLE001 - validate.py is a colleague's work in progress
        print(f"accuracy: force error of {run_dir} not measured: {type(e).__name__}: {e}", file=sys.stderr)
        return nan
    from .. import atomic
    atomic.write_json(cache, outv)
    return outv
