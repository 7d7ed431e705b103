"""The study's tables: one row per run (:func:`collect`) and one per point against the truth (:func:`summarise`)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..resolved import load_resolved
from ..rundir import RESOLVED_NAME, is_finished, load_summary, read_summary
from .config import METRICS, StudyConfig
from .measure import force_error, orifice_means, run_cost
from .points import Point, run_dir_of


def collect(cfg: StudyConfig, points: list[Point], out: Path, quiet: bool = False) -> list[dict[str, Any]]:
    """One row per run: the point, the run's measured values and its cost."""
    w0, k0 = cfg.cg_default
    rows = []
    for p in points:
        for rep, rid in enumerate(p.run_ids):
            d = run_dir_of(out, cfg, p, rid)  # cg points: the base runs
            row: dict[str, Any] = {"axis": p.axis, "value": p.value, "label": p.label, "group": p.group,
                                   "kind": p.kind, "repeat": rep, "run_id": rid, "run_dir": str(d)}
            if not is_finished(d):
                s = read_summary(d) or {}
                row["status"] = s.get("status", "missing")
                row["error"] = s.get("error")
                rows.append(row)
                continue
            s = load_summary(d)
            res = load_resolved(d / RESOLVED_NAME)
            row.update(status="finished", engine=s.engine, seed=res.scene.get("seed"),
                       representation=res.grains.representation,
                       spheres_per_rod=res.atoms_per_grain, aspect_ratio=res.grains.aspect_ratio,
                       stiffness_factor=res.contact.stiffness_factor,
                       dt_over_tc=res.time.dt_s / res.time.contact_time_s,
                       end_reason=s.end_reason, n_grains=s.n_grains_inserted)
            row.update(run_cost(d))
            if p.kind != "force":
                for key in ("initial_flow_rate_grains_per_s", "peak_flow_rate_grains_per_s", "packing_fraction_settled"):
                    row[key] = getattr(s, key)
            else:
                row["packing_fraction_settled"] = s.packing_fraction_settled
            if p.kind == "force":
                if res.grains.representation == "multisphere":
                    row.update(force_error(d))
            else:
                w, k = p.cg if p.cg else (w0, k0)
                row.update(orifice_means(d, w, k))
                if p.kind == "cg":  # a cg point costs its CG, on top of the run
                    row["cg_only"] = True
            rows.append(row)
    return rows


def _mean_std(vals: list[float]) -> tuple[float, float, int]:
    v = [float(x) for x in vals if x is not None and isinstance(x, (int, float)) and math.isfinite(x)]
    if not v:
        return math.nan, math.nan, 0
    return float(np.mean(v)), (float(np.std(v, ddof=1)) if len(v) > 1 else math.nan), len(v)


def summarise(cfg: StudyConfig, points: list[Point], rows: list[dict[str, Any]],
              drift: dict[str, tuple[float, float]]) -> list[dict[str, Any]]:
    """One row per point: mean ± std of each metric over seeds, relative error against the truth of its
    group with its standard error (and whether it exceeds 2 standard errors), mean costs."""
    by_label: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        by_label.setdefault((r["group"], r["label"]), []).append(r)
    # pooled run-to-run spread per metric (for points with a single seed)
    pooled: dict[str, float] = {}
    for key, (col, _, kind) in METRICS.items():
        if kind != "rel":
            continue
        acc, dof = 0.0, 0
        for rs in by_label.values():
            m, s, n = _mean_std([r.get(col) for r in rs if r.get("status") == "finished"])
            if n > 1 and math.isfinite(s) and math.isfinite(m) and m:
                acc += (s / m) ** 2 * (n - 1)
                dof += n - 1
        pooled[key] = math.sqrt(acc / dof) if dof else math.nan
    truth_of = {}
    for p in points:
        if p.kind == "truth":
            rs = [r for r in by_label.get((p.group, p.label), []) if r.get("status") == "finished"]
            truth_of[p.group] = {key: _mean_std([r.get(col) for r in rs]) for key, (col, _, _) in METRICS.items()}
    table = []
    for p in points:
        rs = by_label.get((p.group, p.label), [])
        fin = [r for r in rs if r.get("status") == "finished"]
        row: dict[str, Any] = {"group": p.group, "axis": p.axis, "value": p.value, "label": p.label,
                               "kind": p.kind, "runs": len(rs), "finished": len(fin)}
        if fin:
            f0 = fin[0]
            row.update(engine=f0.get("engine"), spheres_per_rod=f0.get("spheres_per_rod"),
                       stiffness_factor=f0.get("stiffness_factor"), dt_over_tc=f0.get("dt_over_tc"),
                       aspect_ratio=f0.get("aspect_ratio"), n_grains=f0.get("n_grains"),
                       ranks=f0.get("ranks"), end_reasons=",".join(sorted({str(r.get("end_reason")) for r in fin})))
        truth = truth_of.get(p.group, {})
        for key, (col, _, kind) in METRICS.items():
            if key == "energy_drift":
                m, s = drift.get(p.label, (math.nan, math.nan))
                n = cfg.drift_seeds if p.label in drift else 0
            else:
                m, s, n = _mean_std([r.get(col) for r in fin])
            row[f"{key}_mean"], row[f"{key}_std"], row[f"{key}_n"] = m, s, n
            if kind == "rel":
                tm, ts, tn = truth.get(key, (math.nan, math.nan, 0))
                sp = pooled.get(key, math.nan)
                s_c = s if n > 1 and math.isfinite(s) else sp * abs(m) if math.isfinite(m) else math.nan
                s_t = ts if tn > 1 and math.isfinite(ts) else sp * abs(tm) if math.isfinite(tm) else math.nan
                err = (m - tm) / tm if n and tn and tm else math.nan
                unc = math.sqrt(s_c ** 2 / max(n, 1) + s_t ** 2 / max(tn, 1)) / abs(tm) if n and tn and tm else math.nan
            else:
                err, unc = m, (s / math.sqrt(n) if n > 1 and math.isfinite(s) else math.nan)
            row[f"{key}_err"], row[f"{key}_unc"] = err, unc
            row[f"{key}_significant"] = (bool(abs(err) > 2 * unc) if math.isfinite(err) and math.isfinite(unc)
                                         else None)
        for c in ("cpu_s", "wall_s", "simulated_s", "cpu_s_per_sim_s", "cpu_us_per_grain_step", "maxrss_mib",
                  "output_mib", "grain_steps", "cg_cpu_s"):
            row[c] = _mean_std([r.get(c) for r in fin])[0]
        if p.kind == "cg" and math.isfinite(row.get("cg_cpu_s", math.nan)) and row.get("simulated_s"):
            row["cg_cpu_s_per_sim_s"] = row["cg_cpu_s"] / row["simulated_s"]
        table.append(row)
    return table


TABLE_COLUMNS = ["group", "axis", "value", "engine", "spheres_per_rod", "stiffness_factor", "dt_over_tc", "ranks",
                 "n_grains", "finished", "end_reasons"] + \
    [f"{k}_{s}" for k in METRICS for s in ("mean", "std", "n", "err", "unc", "significant")] + \
    ["cpu_s", "wall_s", "simulated_s", "cpu_s_per_sim_s", "cpu_us_per_grain_step", "grain_steps", "maxrss_mib",
     "output_mib", "cg_cpu_s", "cg_cpu_s_per_sim_s"]
