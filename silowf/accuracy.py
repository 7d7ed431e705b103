"""``silowf bench accuracy``: a measured accuracy–cost map of the simulation settings.

Around a fixed small rod scene (a scaled narrow silo, orifice in the increasing-flow-rate range), one
setting is varied at a time (*axes*):

* ``resolution``: multisphere n = 2, 3, 5, 9, 17 spheres per rod (tip-to-tip length kept; LIGGGHTS) and
  the exact spherocylinder (reference engine); superquadric only where the LIGGGHTS build has it;
* ``dt``: dt = t_c/16 … t_c/100 (t_c/10 is refused by the scene model for rods: tip contacts are shorter);
* ``stiffness``: kn/(m_p g/d) = 1e3 … 2e5 (the paper's);
* ``cg``: coarse-graining width w = L/8 … L/2 and kernel (post-processing of the base runs);
* ``output``: what is dumped (``measure``) and how often (``time.dump_interval``);
* ``ranks``: the base on 2 MPI ranks (LIGGGHTS) and the exact engine on 2 threads;
* ``aspect``: the resolution axis again for L/d = 6.1 (default study only).

Every point is a campaign case (:mod:`silowf.campaign`: resumable, one run directory per seed), repeated
with different seeds. Errors are measured against the *truth*, the most accurate affordable setting
(exact spherocylinders, paper stiffness 2e5, dt = t_c/100), as relative differences of the seed means
with the standard error of that difference; a difference below 2 standard errors is reported as
"within noise", not as a trend. Costs are CPU and wall seconds from each run's ``summary.json``, per
simulated second and per grain-step, the engine child's peak RSS and the output bytes.

Writes ``OUT/accuracy_runs.csv`` (one row per run), ``OUT/accuracy_table.csv`` and ``.md`` (one row per
point), ``OUT/energy_drift.csv``, ``OUT/pareto.png`` and ``OUT/recommendation.txt``; see ``docs/accuracy.md``.
"""

from __future__ import annotations

import argparse
import copy
import csv
import json
import math
import os
import platform
import resource
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .errors import InputError

# ====================================================================== the study
#: the base scene of the study (L/d = 3): narrow scaled silo, D_silo/D = 1.83 (increasing flow rate)
BASE_SCENE: dict[str, Any] = {
    "name": "acc", "engine": "liggghts", "seed": 7001,
    "silo": {"diameter": "11 d*", "orifice_diameter": "6 d*"},
    "grains": {"shape": "rod", "diameter": "2.4 mm", "aspect_ratio": 3, "density": 1120,
               "representation": "multisphere", "spheres_per_rod": 5, "count": 250},
    "contact": {"stiffness_factor": 2.0e4, "restitution": 0.9, "friction": 0.3},
    "time": {"dt_fraction": 0.05, "max_settle_time": 1.5, "max_discharge_time": 4.0, "clog_time": 0.4,
             "timeseries_interval": 0.002, "dump_interval": 0.02},
    "measure": ["discharge", "basal_force", "grains"],
}
EXACT = {"engine": "reference", "grains.representation": "exact"}
#: the most accurate setting: exact spherocylinders, paper stiffness, dt = t_c/100
TRUTH = {**EXACT, "contact.stiffness_factor": 2.0e5, "time.dt_fraction": 0.01}
FORCE_MEASURE = ["discharge", "basal_force", "grains", "contacts", "wall_contacts"]
#: a settle-only run (the discharge is cut short) for the same-configuration contact-force error
FORCE_RUN = {"measure": FORCE_MEASURE, "time.max_discharge_time": 0.02, "time.dump_interval": 0.5}

METRICS = {  # key → (column in the per-run table, label, kind) ; kind 'rel' = relative to truth, 'abs' = itself
    "initial_flow": ("initial_flow_rate_grains_per_s", "initial flow rate", "rel"),
    "peak_flow": ("peak_flow_rate_grains_per_s", "peak flow rate", "rel"),
    "phi_settled": ("packing_fraction_settled", "settled packing fraction", "rel"),
    "orifice_phi": ("orifice_phi", "orifice-region ⟨φ⟩", "rel"),
    "orifice_vz": ("orifice_vz_m_per_s", "orifice-region ⟨v_z⟩", "rel"),
    "force": ("force_error_median", "contact force error (median |ΔF|/m_p g)", "abs"),
    "energy_drift": ("energy_drift", "energy drift |ΔE|/E0, closed elastic box", "abs"),
}
AXES = ("resolution", "dt", "stiffness", "cg", "output", "ranks", "aspect")


@dataclass
class StudyConfig:
    name: str
    base: dict[str, Any]
    truth: dict[str, Any]
    repeats: int
    axes: dict[str, list[tuple[Any, dict[str, Any]]]]     # axis → [(value, overrides)]
    force_points: list[tuple[Any, dict[str, Any]]]        # resolution values that get a force run
    cg: list[tuple[float, str]]                           # (w / L, kernel)
    cg_default: tuple[float, str] = (0.25, "gaussian")
    aspect_base: dict[str, Any] = field(default_factory=dict)
    aspect_points: list[tuple[Any, dict[str, Any]]] = field(default_factory=list)
    drift_time_s: float = 0.1
    drift_rods: int = 30
    drift_seeds: int = 3
    wall_time_limit_s: float = 1800.0


def _resolution_points(ns: Sequence[int]) -> list[tuple[Any, dict[str, Any]]]:
    pts: list[tuple[Any, dict[str, Any]]] = [(n, {"grains.spheres_per_rod": n}) for n in ns]
    try:
        from .engines.liggghts import info
        if info().has_superquadric:
            pts.append(("superquadric", {"grains.representation": "superquadric"}))
    except Exception:  # noqa: BLE001 - no LIGGGHTS: no superquadric point
        pass
    pts.append(("exact", dict(EXACT)))
    return pts


def default_config() -> StudyConfig:
    """The default study (≈ 1.5 CPU-h; see :func:`estimate_study`)."""
    return StudyConfig(
        name="default", base=copy.deepcopy(BASE_SCENE), truth=dict(TRUTH), repeats=3,
        axes={
            "resolution": _resolution_points([2, 3, 5, 9, 17]),
            "dt": [(f, {"time.dt_fraction": f}) for f in (0.06, 0.05, 0.02, 0.01)],
            "stiffness": [(k, {"contact.stiffness_factor": k}) for k in (1e3, 5e3, 2e4, 2e5)],
            "output": [("discharge", {"measure": ["discharge"]}),
                       ("discharge+basal", {"measure": ["discharge", "basal_force"]}),
                       ("grains/0.1s", {"time.dump_interval": 0.1}),
                       ("grains/0.02s", {}),
                       ("grains/0.005s", {"time.dump_interval": 0.005}),
                       ("grains+contacts/0.02s", {"measure": FORCE_MEASURE})],
            "ranks": [("liggghts-2", {}), ("exact-2", dict(EXACT))],
        },
        force_points=[(n, {"grains.spheres_per_rod": n}) for n in (2, 3, 5, 9, 17)],
        cg=[(w, k) for k in ("gaussian", "lucy") for w in (0.125, 0.25, 0.5)],
        aspect_base={"grains.aspect_ratio": 6.1, "grains.count": 150},
        aspect_points=[(n, {"grains.spheres_per_rod": n}) for n in (3, 7, 13)] + [("exact", dict(EXACT))],
    )


def quick_config() -> StudyConfig:
    """A few minutes: tiny fill, soft contacts; the truth is the most accurate *affordable* one here."""
    base = copy.deepcopy(BASE_SCENE)
    base["grains"]["count"] = 100
    base["grains"]["spheres_per_rod"] = 3
    base["silo"] = {"diameter": "10 d*", "orifice_diameter": "6 d*"}
    base["contact"]["stiffness_factor"] = 2.0e3
    base["time"].update(max_settle_time=1.0, max_discharge_time=2.0, dump_interval=0.04)
    return StudyConfig(
        name="quick", base=base, truth={**EXACT, "contact.stiffness_factor": 1.0e4, "time.dt_fraction": 0.02},
        repeats=2,
        axes={"resolution": [(2, {"grains.spheres_per_rod": 2}), (3, {}), ("exact", dict(EXACT))],
              "dt": [(0.05, {}), (0.02, {"time.dt_fraction": 0.02})],
              "output": [("discharge", {"measure": ["discharge"]}), ("grains/0.04s", {})]},
        force_points=[(3, {})],
        cg=[(0.25, "gaussian"), (0.5, "gaussian"), (0.25, "lucy")],
        drift_time_s=0.03, drift_rods=20, drift_seeds=2, wall_time_limit_s=600.0,
    )


# ====================================================================== points and campaigns
@dataclass
class Point:
    """One measured point of the map: an axis value, its scene overrides, seeds, ranks."""

    axis: str
    value: Any
    overrides: dict[str, Any]
    repeats: int
    group: str = "L3"           # which base scene (L3, L6)
    ranks: int = 1
    kind: str = "run"           # run | force | cg | truth
    cg: tuple[float, str] | None = None
    run_ids: list[str] = field(default_factory=list)

    @property
    def label(self) -> str:
        v = self.value
        if self.axis == "cg" and self.cg:
            return f"cg: w=L/{1 / self.cg[0]:g}, {self.cg[1]}"
        if isinstance(v, float):
            v = f"{v:g}"
        return f"{self.axis}: {v}"


def _base_for(cfg: StudyConfig, group: str) -> dict[str, Any]:
    from .campaign.spec import _set_path  # noqa: PLC2701 - same dotted-key semantics as campaigns

    base = copy.deepcopy(cfg.base)
    if group == "L6":
        for k, v in cfg.aspect_base.items():
            _set_path(base, tuple(k.split(".")), v)
    return base


def build_points(cfg: StudyConfig, axes: Sequence[str]) -> list[Point]:
    pts = [Point("truth", "truth", dict(cfg.truth), cfg.repeats, kind="truth"),
           Point("base", "base", {}, cfg.repeats)]
    for axis in axes:
        if axis == "cg":
            for w, k in cfg.cg:
                pts.append(Point("cg", f"L/{1 / w:g} {k}", {}, cfg.repeats, kind="cg", cg=(w, k)))
            continue
        if axis == "aspect":
            if not cfg.aspect_points:
                continue
            reps = max(2, cfg.repeats - 1)
            pts.append(Point("aspect", "truth", dict(cfg.truth), reps, group="L6", kind="truth"))
            for v, ov in cfg.aspect_points:
                pts.append(Point("aspect", v, ov, reps, group="L6"))
            continue
        if axis == "resolution":
            for v, ov in cfg.force_points:
                pts.append(Point("force", v, {**ov, **FORCE_RUN}, 1 if cfg.name == "quick" else cfg.repeats,
                                 kind="force"))
        for v, ov in cfg.axes.get(axis, []):
            reps = 1 if axis in ("output", "ranks") else cfg.repeats
            pts.append(Point(axis, v, ov, reps, ranks=2 if axis == "ranks" else 1))
    return pts


def _campaign_dict(name: str, base: dict, blocks: list[dict], ranks: int, cfg: StudyConfig) -> dict:
    return {"name": name, "base": base, "sweeps": blocks, "ranks_per_run": ranks,
            "executor": {"kind": "local", "wall_time_limit_s": cfg.wall_time_limit_s, "hang_timeout_s": 300}}


def _split(cfg: StudyConfig, p: Point) -> tuple[str, dict[str, Any], dict[str, Any]]:
    """(campaign name, base scene, case overrides) of a point. The engine goes into the campaign's base
    (a swept ``engine`` key would collide with the summary's ``engine`` column): one campaign per base
    scene × engine × ranks."""
    base = _base_for(cfg, p.group)
    ov = dict(p.overrides)
    eng = ov.pop("engine", base["engine"])
    if eng != base["engine"]:
        base["engine"] = eng
        if "grains.representation" in ov:
            base["grains"]["representation"] = ov.pop("grains.representation")
    ranks = 1 if p.kind == "cg" else p.ranks
    return f"acc-{cfg.name}-{p.group}-{eng}-np{ranks}", base, ov


def campaigns(cfg: StudyConfig, points: list[Point]):
    """The study's campaigns, with each point's run ids filled in."""
    from .campaign import campaign_from_dict

    groups: dict[str, tuple[dict, int, list[dict]]] = {}
    for p in points:
        if p.kind == "cg":
            continue
        name, base, ov = _split(cfg, p)
        block = {"name": f"p{len(groups.get(name, ({}, 0, []))[2])}", "cases": [ov] if ov else [{}],
                 "repeats": p.repeats}
        one = campaign_from_dict(_campaign_dict(name, base, [block], p.ranks, cfg), source=f"{name}: {p.label}")
        p.run_ids = [r.run_id for r in one.runs]
        groups.setdefault(name, (base, p.ranks, []))[2].append(block)
    out = [(name, campaign_from_dict(_campaign_dict(name, base, blocks, ranks, cfg), source=name))
           for name, (base, ranks, blocks) in groups.items()]
    base_pt = next(p for p in points if p.axis == "base")
    for p in points:
        if p.kind == "cg":
            p.run_ids = list(base_pt.run_ids)
    return out


# ====================================================================== running
def run_with_rusage(scene, run_dir, **kw):
    """:func:`silowf.runner.run_scene`, then the engine child's peak RSS into ``accuracy_rusage.json``.

    The campaign worker is a fresh process per run, so RUSAGE_CHILDREN's ``ru_maxrss`` is the largest
    engine process of this run (with MPI: the largest rank, mpirun included)."""
    from . import atomic
    from .runner import run_scene

    s = run_scene(scene, run_dir, **kw)
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    atomic.write_json(Path(run_dir) / "accuracy_rusage.json",
                      {"child_maxrss_kib": ru.ru_maxrss, "child_cpu_s": ru.ru_utime + ru.ru_stime})
    return s


def run_study(cfg: StudyConfig, points: list[Point], out: Path, max_parallel: int | None = None,
              quiet: bool = False) -> dict[str, Path]:
    """Run (or resume) the study's campaigns under ``out/campaigns/<name>``; returns name → out root."""
    from .campaign import run_campaign

    roots = {}
    for name, c in campaigns(cfg, points):
        root = out / "campaigns" / name
        if not quiet:
            print(f"accuracy: campaign {name}: {len(c.runs)} runs → {root}", file=sys.stderr)
        run_campaign(c, out_root=root, runner="silowf.accuracy:run_with_rusage", check=True,
                     max_parallel=max_parallel or c.executor.max_parallel or max(1, (os.cpu_count() or 1) // c.spec.ranks_per_run),
                     progress=not quiet)
        roots[name] = root
    return roots


# ====================================================================== measuring one run
def _steady_window(summary: dict, t0: float, t1: float) -> tuple[float, float]:
    si = summary.get("steady_interval_s")
    if si and si[0] is not None and si[1] is not None and si[1] > si[0]:
        return float(si[0]), float(si[1])
    return t0 + 0.2 * (t1 - t0), t1 - 0.1 * (t1 - t0)


def _dir_bytes(p: Path) -> int:
    return sum(f.stat().st_size for f in p.rglob("*") if f.is_file()) if p.is_dir() else 0


def run_cost(run_dir: Path) -> dict[str, Any]:
    """CPU/wall, simulated time, grain-steps (from the time series), peak RSS, output bytes of one run."""
    from .io import read_timeseries

    s = json.loads((run_dir / "summary.json").read_text())
    res = json.loads((run_dir / "scene.resolved.json").read_text())
    per = max(1, int(res["grains"].get("spheres_per_rod") or 1))
    dt = float(res["time"]["dt_s"])
    out: dict[str, Any] = {"cpu_s": s.get("cpu_time_s"), "wall_s": s.get("wall_time_s"), "ranks": s.get("ranks")}
    sim = s.get("end_time_s")
    grain_steps = math.nan
    tsp = run_dir / "dumps" / "timeseries.txt"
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
    ru = run_dir / "accuracy_rusage.json"
    out["maxrss_mib"] = json.loads(ru.read_text())["child_maxrss_kib"] / 1024 if ru.is_file() else math.nan
    out["output_mib"] = (_dir_bytes(run_dir / "dumps") + ((run_dir / "trajectory.h5").stat().st_size
                                                           if (run_dir / "trajectory.h5").is_file() else 0)) / 2 ** 20
    return out


def orifice_means(run_dir: Path, w_over_L: float, kernel: str) -> dict[str, float]:
    """⟨φ⟩ and ⟨v_z⟩ of the orifice region over the steady interval, CG with w = w_over_L · L; cached in
    ``RUN_DIR/accuracy_cg_<kernel>_<w>.json`` with the CG's CPU time."""
    cache = run_dir / f"accuracy_cg_{kernel}_{w_over_L:g}.json"
    if cache.is_file():
        return json.loads(cache.read_text())
    nan = {"orifice_phi": math.nan, "orifice_vz_m_per_s": math.nan, "cg_cpu_s": math.nan}
    if not (run_dir / "trajectory.h5").is_file():
        return nan
    import pandas as pd
    from cg.run_fields import compute_run_fields

    from . import atomic

    s = json.loads((run_dir / "summary.json").read_text())
    res = json.loads((run_dir / "scene.resolved.json").read_text())
    L = float(res["grains"]["length_m"])
    t_open = float(s.get("open_time_s") or 0.0)
    t_end = float(s.get("t_end_s") or s.get("end_time_s") or t_open)
    t0, t1 = _steady_window(s, t_open, t_end)
    c0 = time.process_time()
    tmp = run_dir / f"accuracy_cg_{kernel}_{w_over_L:g}.h5"
    try:
        compute_run_fields(run_dir, out=tmp, width=w_over_L * L, kernel=kernel, times=[(t0, t1)], plot=False)
    except Exception as e:  # noqa: BLE001 - a run with too few frames: no orifice values
        print(f"accuracy: CG of {run_dir} failed: {e}", file=sys.stderr)
        return nan
    cpu = time.process_time() - c0
    orr = pd.read_csv(run_dir / "orifice_region.csv")
    sel = (orr["time_s"] >= t0) & (orr["time_s"] <= t1)
    if not sel.any():
        sel = orr["time_s"] > orr["time_s"].iloc[0]
    outv = {"orifice_phi": float(orr.loc[sel, "phi"].mean()), "orifice_vz_m_per_s": float(orr.loc[sel, "vz_m_per_s"].mean()),
            "cg_cpu_s": cpu, "window_s": [t0, t1]}
    atomic.write_json(cache, outv)
    for f in (tmp, tmp.with_suffix(".xdmf")):
        f.unlink(missing_ok=True)
    return outv


def force_error(run_dir: Path) -> dict[str, float]:
    """Same-configuration contact-force error of a multisphere run (``silowf.validate.same_configuration``
    on the settled first frame): median and 95th percentile of |F_ms − F_exact| / m_p g per grain."""
    cache = run_dir / "accuracy_force.json"
    if cache.is_file():
        return json.loads(cache.read_text())
    nan = {"force_error_median": math.nan, "force_error_p95": math.nan}
    try:
        from .validate import same_configuration
        r = same_configuration(run_dir)
        outv = {"force_error_median": float(r["force"]["median"]), "force_error_p95": float(r["force"]["p95"])}
    except Exception as e:  # noqa: BLE001 - validate.py is a colleague's work in progress
        print(f"accuracy: force error of {run_dir} not measured: {type(e).__name__}: {e}", file=sys.stderr)
        return nan
    from . import atomic
    atomic.write_json(cache, outv)
    return outv


# ====================================================================== energy drift (reference engine)
def energy_drift(resolved: dict[str, Any], t_sim: float, n_rods: int, seed: int) -> tuple[float, float]:
    """|ΔE|/E0 of a closed elastic box (e_n = 1, μ = 0, no damping) of exact rods with the scene's kn and dt
    over ``t_sim`` simulated seconds (E includes m g z); returns (drift, CPU s)."""
    from .reference import ReferenceEngine, SiloGeometry, params_from_paper, random_fill

    g = resolved["grains"]
    d, L = g["diameter_m"], g["length_m"]
    p = params_from_paper(d, L, g["density_kg_m3"], k=resolved["contact"]["stiffness_factor"],
                          dt_fraction=resolved["time"]["dt_s"] / resolved["time"]["contact_time_s"])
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
    from .scene import resolve, scene_from_dict
    from .campaign.spec import _set_path  # noqa: PLC2701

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
        data = _base_for(cfg, p.group)
        for k, v in p.overrides.items():
            _set_path(data, tuple(k.split(".")), v)
        r = resolve(scene_from_dict(data))
        key = f"k={r['contact']['stiffness_factor']:g} dt/tc={r['time']['dt_s'] / r['time']['contact_time_s']:.4g}"
        if key in cache:
            row = cache[key]
        else:
            vals = [energy_drift(r, cfg.drift_time_s, cfg.drift_rods, seed=1 + s) for s in range(cfg.drift_seeds)]
            row = {"key": key, "stiffness_factor": r["contact"]["stiffness_factor"],
                   "dt_over_tc": r["time"]["dt_s"] / r["time"]["contact_time_s"],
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


# ====================================================================== the table
def _run_dir(out: Path, cfg: StudyConfig, p: Point, rid: str) -> Path:
    return out / "campaigns" / _split(cfg, p)[0] / "runs" / rid


def collect(cfg: StudyConfig, points: list[Point], out: Path, quiet: bool = False) -> list[dict[str, Any]]:
    """One row per run: the point, the run's measured values and its cost."""
    from .runner import is_finished

    w0, k0 = cfg.cg_default
    rows = []
    for p in points:
        for rep, rid in enumerate(p.run_ids):
            d = _run_dir(out, cfg, p, rid)  # cg points: the base runs
            row: dict[str, Any] = {"axis": p.axis, "value": p.value, "label": p.label, "group": p.group,
                                   "kind": p.kind, "repeat": rep, "run_id": rid, "run_dir": str(d)}
            if not is_finished(d):
                s = json.loads((d / "summary.json").read_text()) if (d / "summary.json").is_file() else {}
                row["status"] = s.get("status", "missing")
                row["error"] = s.get("error")
                rows.append(row)
                continue
            s = json.loads((d / "summary.json").read_text())
            res = json.loads((d / "scene.resolved.json").read_text())
            row.update(status="finished", engine=s.get("engine"), seed=res.get("scene", {}).get("seed"),
                       representation=res["grains"]["representation"],
                       spheres_per_rod=res["grains"]["spheres_per_rod"], aspect_ratio=res["grains"]["aspect_ratio"],
                       stiffness_factor=res["contact"]["stiffness_factor"],
                       dt_over_tc=res["time"]["dt_s"] / res["time"]["contact_time_s"],
                       end_reason=s.get("end_reason"), n_grains=s.get("n_grains_inserted"))
            row.update(run_cost(d))
            if p.kind != "force":
                for key in ("initial_flow_rate_grains_per_s", "peak_flow_rate_grains_per_s", "packing_fraction_settled"):
                    row[key] = s.get(key)
            else:
                row["packing_fraction_settled"] = s.get("packing_fraction_settled")
            if p.kind == "force":
                if res["grains"]["representation"] == "multisphere":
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


def _f(v: Any, spec: str = ".3g") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, float):
        return format(v, spec)
    return str(v)


def _err_cell(row: dict, key: str) -> str:
    if row.get("kind") == "truth" and METRICS[key][2] == "rel":
        m, sd = row.get(f"{key}_mean"), row.get(f"{key}_std")
        return "truth" if m is None or not math.isfinite(m) else \
            f"{m:.4g}" + (f" ± {100 * sd / abs(m):.0f} %" if sd is not None and math.isfinite(sd) and m else "")
    e, u, sig = row.get(f"{key}_err"), row.get(f"{key}_unc"), row.get(f"{key}_significant")
    if e is None or not math.isfinite(e):
        return "–"
    kind = METRICS[key][2]
    if kind == "abs":
        return f"{e:.2g}" + (f" ± {u:.1g}" if u is not None and math.isfinite(u) else "")
    txt = f"{100 * e:+.1f} ± {100 * u:.1f} %" if u is not None and math.isfinite(u) else f"{100 * e:+.1f} %"
    return txt if sig else f"{txt} (noise)" if sig is False else txt


def write_tables(table: list[dict], rows: list[dict], out: Path, meta: dict[str, Any]) -> tuple[Path, Path, Path]:
    from . import atomic

    runs_csv = out / "accuracy_runs.csv"
    cols = sorted({k for r in rows for k in r}, key=lambda k: (k not in ("axis", "value", "label", "repeat"), k))
    with open(runs_csv, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        w.writerows(rows)
    tab_csv = out / "accuracy_table.csv"
    with open(tab_csv, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=TABLE_COLUMNS, extrasaction="ignore")
        w.writeheader()
        w.writerows(table)
    lines = [f"Accuracy–cost table ({meta['config']} study), {meta['date']}, {meta['machine']}; "
             f"command: `{meta['command']}`.", "",
             "Errors: relative difference of the seed means from the truth ± its standard error; "
             "'(noise)' = below 2 standard errors (not a trend). Force: median |F_ms − F_exact|/m_p g on the settled "
             "bed (absolute). Drift: |ΔE|/E0, closed elastic box, exact rods with the point's kn and dt.", "",
             "| point | runs | initial flow | peak flow | φ settled | orifice ⟨φ⟩ | orifice ⟨v_z⟩ | force err | "
             "energy drift | CPU s | wall s | CPU s / sim s | CPU µs / grain-step | max RSS MiB | output MiB |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in table:
        name = r["label"] if r["group"] == "L3" else f"L/d=6.1 {r['label']}"
        cpu_sim = r.get("cpu_s_per_sim_s")
        if r["kind"] == "cg":
            cpu_sim_txt = f"+{_f(r.get('cg_cpu_s_per_sim_s'))} (CG)"
        else:
            cpu_sim_txt = _f(cpu_sim)
        lines.append(f"| {name} | {r['finished']}/{r['runs']} | {_err_cell(r, 'initial_flow')} | {_err_cell(r, 'peak_flow')} | "
                     f"{_err_cell(r, 'phi_settled')} | {_err_cell(r, 'orifice_phi')} | {_err_cell(r, 'orifice_vz')} | "
                     f"{_err_cell(r, 'force')} | {_err_cell(r, 'energy_drift')} | {_f(r.get('cpu_s'))} | {_f(r.get('wall_s'))} | "
                     f"{cpu_sim_txt} | {_f(r.get('cpu_us_per_grain_step'))} | {_f(r.get('maxrss_mib'))} | "
                     f"{_f(r.get('output_mib'))} |")
    truth = [r for r in table if r["kind"] == "truth"]
    lines += ["", "Truth values (mean ± std over seeds): " + "; ".join(
        f"{'L/d=6.1 ' if t['group'] == 'L6' else ''}{METRICS[k][1]} {_f(t[f'{k}_mean'], '.4g')} ± {_f(t[f'{k}_std'], '.2g')}"
        for t in truth for k in ("initial_flow", "peak_flow", "phi_settled", "orifice_phi", "orifice_vz"))]
    md = out / "accuracy_table.md"
    atomic.write_text(md, "\n".join(lines) + "\n")
    return runs_csv, tab_csv, md


# ====================================================================== Pareto figure, recommendation
def pareto_figure(table: list[dict], path: Path, budget: float | None = None) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(METRICS)
    fig, axs = plt.subplots(2, 4, figsize=(17, 8))
    for ax, key in zip(axs.flat, keys):
        kind = METRICS[key][2]
        for axis in sorted({r["axis"] for r in table if r["kind"] not in ("truth",)}):
            pts = [r for r in table if r["axis"] == axis and r["kind"] != "truth"]
            xs, ys, es, sig = [], [], [], []
            for r in pts:
                x = r.get("cpu_s_per_sim_s")
                if r["kind"] == "cg" and math.isfinite(r.get("cg_cpu_s_per_sim_s", math.nan)):
                    x = (x or 0) + r["cg_cpu_s_per_sim_s"]
                y, u = r.get(f"{key}_err"), r.get(f"{key}_unc")
                if x is None or y is None or not (math.isfinite(x) and math.isfinite(y)):
                    continue
                xs.append(x)
                ys.append(abs(y) * (100 if kind == "rel" else 1))
                es.append((u if u is not None and math.isfinite(u) else 0) * (100 if kind == "rel" else 1))
                sig.append(bool(r.get(f"{key}_significant")))
            if not xs:
                continue
            o = np.argsort(xs)
            xs, ys, es, sig = (np.asarray(a)[o] for a in (xs, ys, es, sig))
            line, = ax.plot(xs, ys, "-", alpha=0.6, label=axis)
            ax.errorbar(xs, ys, yerr=es, fmt="none", ecolor=line.get_color(), alpha=0.5)
            ax.scatter(xs[sig], ys[sig], color=line.get_color(), zorder=3)
            ax.scatter(xs[~sig], ys[~sig], facecolors="none", edgecolors=line.get_color(), zorder=3)
        if budget and kind == "rel":
            ax.axhline(100 * budget, color="k", ls=":", lw=1)
        ax.set_xscale("log")
        ax.set_yscale("symlog", linthresh=0.5 if kind == "rel" else 1e-6)
        ax.set_title(METRICS[key][1], fontsize=9)
        ax.set_xlabel("CPU s per simulated s")
        ax.set_ylabel("|error| %" if kind == "rel" else "value")
        ax.legend(fontsize=7)
    axs.flat[-1].axis("off")
    axs.flat[-1].text(0, 0.5, "filled: error > 2 standard errors\nopen: within noise\nbars: ±1 standard error\n"
                      "cg: cost = run + CG", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def parse_budget(text: str) -> float:
    t = str(text).strip()
    try:
        v = float(t[:-1]) / 100.0 if t.endswith("%") else float(t)
    except ValueError:
        raise InputError(f"--budget: give a fraction (0.05) or a percentage (5%) (got {text!r})") from None
    if not 0 < v < 10:
        raise InputError(f"--budget: must be within (0, 1000 %) (got {text!r})")
    return v


def recommend(table: list[dict], budget: float, metric: str = "peak_flow", group: str = "L3") -> str:
    """The cheapest measured point (CPU s per simulated s) whose error in ``metric`` is within ``budget``.

    A point qualifies when |error| + 2 standard errors ≤ budget (demonstrably within the budget); if none
    does, the cheapest with |error| ≤ budget is named with that caveat. Derived from the table only."""
    col, label, kind = METRICS[metric]
    pts = [r for r in table if r["group"] == group and r["kind"] not in ("force", "truth", "cg")
           and math.isfinite(r.get(f"{metric}_err", math.nan)) and math.isfinite(r.get("cpu_s_per_sim_s", math.nan))]
    truth = next((r for r in table if r["group"] == group and r["kind"] == "truth"), None)
    tcost = f"{truth['cpu_s_per_sim_s']:.3g}" if truth and math.isfinite(truth.get("cpu_s_per_sim_s", math.nan)) else "?"

    def unc(r):
        u = r.get(f"{metric}_unc")
        return u if u is not None and math.isfinite(u) else 0.0

    sure = sorted((r for r in pts if abs(r[f"{metric}_err"]) + 2 * unc(r) <= budget), key=lambda r: r["cpu_s_per_sim_s"])
    maybe = sorted((r for r in pts if abs(r[f"{metric}_err"]) <= budget), key=lambda r: r["cpu_s_per_sim_s"])
    pct = f"{100 * budget:g} %"
    if sure:
        r, note = sure[0], ""
    elif maybe:
        r, note = maybe[0], (" — but its uncertainty (2 standard errors) reaches past the budget: more seeds needed "
                             "to be sure")
    else:
        best = min(pts, key=lambda r: abs(r[f"{metric}_err"]), default=None)
        if best is None:
            return f"for ≤ {pct} error in {label}: nothing measured yet"
        return (f"for ≤ {pct} error in {label}: no measured setting qualifies; the closest is {best['label']} "
                f"({100 * best[f'{metric}_err']:+.1f} ± {100 * unc(best):.1f} %, {best['cpu_s_per_sim_s']:.3g} "
                f"CPU-s per simulated second); the truth costs {tcost}")
    return (f"for ≤ {pct} error in {label} use {r['label']} (other settings as the base: "
            f"{_describe(r)}), costing {r['cpu_s_per_sim_s']:.3g} CPU-s per simulated second "
            f"(measured error {100 * r[f'{metric}_err']:+.1f} ± {100 * unc(r):.1f} %; the truth costs {tcost}){note}")


def _describe(r: dict) -> str:
    eng = "exact spherocylinders (reference engine)" if r.get("engine") == "reference" else \
        f"multisphere n = {r.get('spheres_per_rod')}"
    return (f"{eng}, kn = {_f(r.get('stiffness_factor'))} m_p g/d, dt = t_c/{1 / r['dt_over_tc']:.3g}"
            if r.get("dt_over_tc") else eng)


# ====================================================================== cost estimate of the study
def estimate_study(cfg: StudyConfig, points: list[Point]) -> dict[str, float]:
    """Predicted CPU seconds of the study's runs from :func:`silowf.cost.estimate_measured`."""
    from .cost import estimate_measured

    tot_cpu, n = 0.0, 0
    for _name, c in campaigns(cfg, points):
        for r in c.runs:
            e = estimate_measured(r.scene, r.ranks)
            tot_cpu += e["cpu_s"] + 5.0  # + the worker's Python start-up and post-processing (≈ 3–5 s measured)
            n += 1
    return {"runs": n, "cpu_s": tot_cpu, "wall_s_2_cores": tot_cpu / min(2, os.cpu_count() or 1)}


# ====================================================================== the command
def study(quick: bool = False, out: str | Path | None = None, axes: Sequence[str] | None = None,
          budget: float = 0.05, metric: str = "peak_flow", max_parallel: int | None = None, dry_run: bool = False,
          quiet: bool = False, command: str | None = None) -> dict[str, Any]:
    cfg = quick_config() if quick else default_config()
    axes = list(axes) if axes else [a for a in AXES if a in cfg.axes or a == "cg" or (a == "aspect" and cfg.aspect_points)]
    bad = [a for a in axes if a not in AXES]
    if bad:
        raise InputError(f"--axes: unknown axis {', '.join(bad)} (allowed: {', '.join(AXES)})")
    out = Path(out or f"runs/accuracy-{cfg.name}")
    points = build_points(cfg, axes)
    est = estimate_study(cfg, points)
    msg = (f"accuracy: {cfg.name} study, axes {', '.join(axes)}: {est['runs']} runs, estimated "
           f"{est['cpu_s'] / 3600:.2g} CPU-h ≈ {est['wall_s_2_cores'] / 60:.0f} min on 2 idle cores "
           "(silowf.cost.estimate_measured)")
    print(msg, file=sys.stderr)
    if dry_run:
        return {"estimate": est}
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    run_study(cfg, points, out, max_parallel=max_parallel, quiet=quiet)
    rows = collect(cfg, points, out, quiet=quiet)
    drift = drift_table(cfg, points, out)
    table = summarise(cfg, points, rows, drift)
    meta = {"config": cfg.name, "date": time.strftime("%Y-%m-%d %H:%M"),
            "machine": f"{platform.node()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the end",
            "command": command or f"silowf bench accuracy{' --quick' if quick else ''} -o {out}"}
    runs_csv, tab_csv, md = write_tables(table, rows, out, meta)
    fig = pareto_figure(table, out / "pareto.png", budget)
    recs = [recommend(table, budget, metric)]
    for m in ("initial_flow", "phi_settled", "orifice_phi", "orifice_vz"):
        if m != metric:
            recs.append(recommend(table, budget, m))
    from . import atomic
    atomic.write_text(out / "recommendation.txt", "\n".join(recs) + "\n")
    atomic.write_json(out / "accuracy_meta.json", {**meta, "estimate": est, "elapsed_wall_s": time.time() - t0,
                                                    "axes": axes, "budget": budget})
    print(recs[0])
    for f in (runs_csv, tab_csv, md, fig, out / "recommendation.txt"):
        print(f"wrote {f}")
    return {"table": table, "rows": rows, "recommendation": recs, "out": out, "estimate": est}


def _cmd(a: argparse.Namespace) -> int:
    axes = [x.strip() for x in a.axes.split(",") if x.strip()] if a.axes else None
    cmd = "silowf bench accuracy " + " ".join(sys.argv[3:]) if len(sys.argv) > 2 else None
    study(quick=a.quick, out=a.output, axes=axes, budget=parse_budget(a.budget), metric=a.metric,
          max_parallel=a.max_parallel, dry_run=a.dry_run, quiet=a.quiet, command=cmd)
    return 0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quick", action="store_true", help="a few minutes: tiny fill, few points, 2 seeds")
    p.add_argument("-o", "--output", default=None, help="output folder (default runs/accuracy-default|quick)")
    p.add_argument("--axes", default=None, help=f"comma-separated subset of {','.join(AXES)}")
    p.add_argument("--budget", default="5%", help="error budget for the recommendation (default 5%%)")
    p.add_argument("--metric", default="peak_flow", choices=[k for k, v in METRICS.items() if v[2] == "rel"])
    p.add_argument("--max-parallel", type=int, default=None, help="runs at once (default cores / ranks)")
    p.add_argument("--dry-run", action="store_true", help="print the cost estimate only")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=_cmd)


def register(subparsers) -> None:
    """``silowf bench accuracy``; shares a ``bench`` verb another module may have registered."""
    bench = subparsers.choices.get("bench") if hasattr(subparsers, "choices") else None
    if bench is None:
        bench = subparsers.add_parser("bench", help="benchmarks: accuracy–cost map")
        bench_sub = bench.add_subparsers(dest="bench_command", required=True)
    else:
        bench_sub = next(a for a in bench._actions if isinstance(a, argparse._SubParsersAction))  # noqa: SLF001
    add_arguments(bench_sub.add_parser("accuracy", help="measured accuracy–cost map"))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="benchmarks/accuracy_cost.py", description=__doc__.split("\n")[0])
    add_arguments(p)
    a = p.parse_args(argv)
    try:
        return a.func(a)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
