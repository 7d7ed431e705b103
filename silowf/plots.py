"""Discharge figures (paper figs 2, 3, 4 and 5), each written as a PNG plus the CSV behind it.

x axis convention for "versus mass" figures: the paper plots against the mass ``m`` in the silo;
here ``m/m_Dsilo`` is drawn **decreasing to the right** (the axis is inverted), so the discharge
proceeds from left to right as in the time plots.  Axis labels say so.

Files written by :func:`plot_run` (prefix ``<name>_``) and :func:`report`:

* ``*_vs_mass.png`` / ``.csv``: flow rate (grains/s, top) and ``F_b/W_Dsilo`` (bottom) vs
  ``m/m_Dsilo`` (paper figs 2, 5);
* ``*_vs_time.png`` / ``.csv``: the same vs time since the opening (paper fig 3c,d);
* ``report_rates.png`` / ``.csv``: initial and peak flow rate and their ratio vs ``D/d*`` with
  one line per ``L/d`` (paper fig 4), in :func:`report` only;
* ``report_summary.csv``: one row per run.

The CSVs are long tables: one row per (run, sample) with the run label and its parameters, so
the figure can be redrawn from them alone.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from silowf.errors import InputError  # noqa: E402

__all__ = ["RunData", "load_run", "plot_run", "plot_vs_mass", "plot_vs_time", "report"]

MASS_XLABEL = r"mass in silo $m/m_{D_\mathrm{silo}}$  (decreasing $\rightarrow$: discharge runs left to right)"
TIME_XLABEL = "time since the orifice opened $t - t_\\mathrm{open}$ (s)"
RATE_YLABEL = "flow rate (grains/s)"
FB_YLABEL = r"basal force $F_b/W_{D_\mathrm{silo}}$"


class RunData:
    """What the figures need from one run directory."""

    def __init__(self, label: str, table: pd.DataFrame, meta: dict[str, Any]):
        self.label = label
        self.table = table
        self.meta = meta

    @property
    def title(self) -> str:
        m = self.meta
        parts = []
        if m.get("d_star_m") is not None:
            parts.append(f"$d^*$ = {m['d_star_m'] * 1e3:.3g} mm")
        if m.get("D_over_d_star") is not None:
            parts.append(f"$D/d^*$ = {m['D_over_d_star']:.3g}")
        if m.get("aspect_ratio") is not None:
            parts.append(f"$L/d$ = {m['aspect_ratio']:.3g}")
        return ", ".join(parts)

    @property
    def short(self) -> str:
        m = self.meta
        bits = []
        if m.get("aspect_ratio") is not None:
            bits.append(f"L/d={m['aspect_ratio']:.3g}")
        if m.get("D_over_d_star") is not None:
            bits.append(f"D/d*={m['D_over_d_star']:.3g}")
        return " ".join(bits) or self.label


def _read_json(p: Path) -> dict:
    """A run's JSON object (``summary.json``, ``scene.resolved.json``); {} if the file is absent,
    InputError if it is not a readable JSON object."""
    if not os.path.lexists(p):
        return {}
    try:
        d = json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"{p}: not a readable JSON file ({getattr(exc, 'strerror', None) or exc})") from exc
    if not isinstance(d, dict):
        raise InputError(f"{p}: expected a JSON object, found {type(d).__name__}")
    return d


def _section(d: dict, key: str, p: Path) -> dict:
    sec = d.get(key, {})
    if not isinstance(sec, dict):
        raise InputError(f"{p}: '{key}' must be an object, found {json.dumps(sec)[:40]}")
    return sec


def _number(d: dict, key: str, p: Path) -> float | None:
    """``d[key]`` as a float, None if absent or null; InputError if it is not a number."""
    v = d.get(key)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InputError(f"{p}: {key} = {json.dumps(v)[:40]}, expected a number")
    return float(v)


def load_run(run_dir: str | os.PathLike) -> RunData:
    """Read ``discharge.csv``, ``summary.json`` and ``scene.resolved.json`` of a run (each checked:
    InputError naming the file)."""
    from silowf.discharge import read_discharge_csv

    run_dir = Path(run_dir)
    table = read_discharge_csv(run_dir / "discharge.csv")
    sp, rp = run_dir / "summary.json", run_dir / "scene.resolved.json"
    summary = _read_json(sp)
    res = _read_json(rp)
    g, silo = _section(res, "grains", rp), _section(res, "silo", rp)
    ar = _number(g, "aspect_ratio", rp)
    if ar is None and g.get("shape") == "sphere":
        ar = 1.0
    meta = {
        "run": run_dir.name,
        "d_star_m": _number(g, "d_star_m", rp),
        "D_over_d_star": _number(silo, "D_over_d_star", rp),
        "aspect_ratio": ar,
        "shape": g.get("shape"),
        "n_grains_inserted": summary.get("n_grains_inserted"),
        "m_Dsilo_kg": _number(summary, "m_Dsilo_kg", sp),
        "W_Dsilo_N": _number(summary, "W_Dsilo_N", sp),
        "initial_flow_rate_grains_per_s": _number(summary, "initial_flow_rate_grains_per_s", sp),
        "peak_flow_rate_grains_per_s": _number(summary, "peak_flow_rate_grains_per_s", sp),
        "flow_rate_ratio": _number(summary, "flow_rate_ratio", sp),
        "flow_rate_classification": summary.get("flow_rate_classification"),
        "status": summary.get("status"),
    }
    return RunData(run_dir.name, table, meta)


def _t_since_open(df: pd.DataFrame) -> np.ndarray:
    if "t_since_open_s" in df.columns:
        return df["t_since_open_s"].to_numpy()
    return (df["time_s"] - df["time_s"].iloc[0]).to_numpy()


def _curve_table(runs: Sequence[RunData]) -> pd.DataFrame:
    rows = []
    for r in runs:
        df = r.table
        part = pd.DataFrame({
            "run": r.label,
            "D_over_d_star": r.meta.get("D_over_d_star"),
            "aspect_ratio": r.meta.get("aspect_ratio"),
            "d_star_m": r.meta.get("d_star_m"),
            "t_since_open_s": _t_since_open(df),
            "m_over_mDsilo": df["m_over_mDsilo"].to_numpy(),
            "flow_rate_grains_per_s": df["flow_rate_grains_per_s"].to_numpy(),
            "Fb_over_WDsilo": df["Fb_over_WDsilo"].to_numpy(),
        })
        if "edge_affected" in df.columns:
            part["edge_affected"] = df["edge_affected"].to_numpy()
        rows.append(part)
    return pd.concat(rows, ignore_index=True) if rows else pd.DataFrame()


def _atomic_csv(df: pd.DataFrame, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        df.to_csv(tmp, index=False, float_format="%.8g")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _atomic_savefig(fig, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.png")
    try:
        fig.savefig(tmp, dpi=120)
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        if tmp.exists():
            tmp.unlink()


def _title(runs: Sequence[RunData]) -> str:
    if len(runs) == 1:
        return runs[0].title
    common = {}
    for key, fmt in (("d_star_m", "$d^*$ = {:.3g} mm"), ("aspect_ratio", "$L/d$ = {:.3g}"),
                     ("D_over_d_star", "$D/d^*$ = {:.3g}")):
        vals = {r.meta.get(key) for r in runs}
        if len(vals) == 1 and None not in vals:
            v = vals.pop()
            common[key] = fmt.format(v * 1e3 if key == "d_star_m" else v)
    return ", ".join(common.values()) or f"{len(runs)} runs"


def _plot_two_panel(runs: Sequence[RunData], x: str, out_png: Path, xlabel: str,
                    invert: bool) -> None:
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.4, 6.4), sharex=True)
    for r in runs:
        df = r.table
        xv = _t_since_open(df) if x == "t" else df["m_over_mDsilo"].to_numpy()
        label = r.short if len(runs) > 1 else None
        a1.plot(xv, df["flow_rate_grains_per_s"].to_numpy(), lw=1.4, label=label)
        a2.plot(xv, df["Fb_over_WDsilo"].to_numpy(), lw=1.4, label=label)
    a1.set_ylabel(RATE_YLABEL)
    a2.set_ylabel(FB_YLABEL)
    a2.set_xlabel(xlabel)
    if invert:
        a2.invert_xaxis()
    for a in (a1, a2):
        a.grid(alpha=0.3)
    for a, col in ((a1, "flow_rate_grains_per_s"), (a2, "Fb_over_WDsilo")):
        top = np.nanmax([np.nanmax(r.table[col].to_numpy(dtype=float), initial=0.0) for r in runs])
        a.set_ylim(0, 1.12 * top if np.isfinite(top) and top > 0 else 1.0)
    if len(runs) > 1:
        a1.legend(fontsize=8)
    fig.suptitle(_title(runs), fontsize=11)
    fig.tight_layout()
    _atomic_savefig(fig, out_png)


def plot_vs_mass(runs: Sequence[RunData], out_png: str | os.PathLike) -> list[Path]:
    """Flow rate and F_b/W_Dsilo vs m/m_Dsilo (paper figs 2 and 5); writes PNG + CSV."""
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    csv = out_png.with_suffix(".csv")
    _atomic_csv(_curve_table(runs), csv)
    _plot_two_panel(runs, "m", out_png, MASS_XLABEL, invert=True)
    return [out_png, csv]


def plot_vs_time(runs: Sequence[RunData], out_png: str | os.PathLike) -> list[Path]:
    """Flow rate and F_b/W_Dsilo vs time since opening (paper fig 3c,d); writes PNG + CSV."""
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    csv = out_png.with_suffix(".csv")
    _atomic_csv(_curve_table(runs), csv)
    _plot_two_panel(runs, "t", out_png, TIME_XLABEL, invert=False)
    return [out_png, csv]


def plot_run(run_dir: str | os.PathLike, out_dir: str | os.PathLike | None = None) -> list[Path]:
    """Both figures for one run (default ``RUN_DIR/plots``)."""
    run = load_run(run_dir)
    out = Path(out_dir) if out_dir is not None else Path(run_dir) / "plots"
    out.mkdir(parents=True, exist_ok=True)
    files = plot_vs_mass([run], out / f"{run.label}_vs_mass.png")
    files += plot_vs_time([run], out / f"{run.label}_vs_time.png")
    return files


def _summary_table(runs: Sequence[RunData]) -> pd.DataFrame:
    rows = []
    for r in runs:
        m = dict(r.meta)
        qi, qp = m.get("initial_flow_rate_grains_per_s"), m.get("peak_flow_rate_grains_per_s")
        if m.get("flow_rate_ratio") is None and qi and qp:
            m["flow_rate_ratio"] = qp / qi
        rows.append(m)
    return pd.DataFrame(rows)


def plot_rates(runs: Sequence[RunData], out_png: str | os.PathLike) -> list[Path]:
    """Initial, peak flow rate and ratio vs D/d*, one line per L/d (paper fig 4)."""
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    tab = _summary_table(runs)
    csv = out_png.with_suffix(".csv")
    cols = ["run", "aspect_ratio", "D_over_d_star", "initial_flow_rate_grains_per_s",
            "peak_flow_rate_grains_per_s", "flow_rate_ratio", "flow_rate_classification"]
    tab = tab.reindex(columns=cols).sort_values(["aspect_ratio", "D_over_d_star"],
                                                na_position="last")
    _atomic_csv(tab, csv)
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.6))
    keys = [("initial_flow_rate_grains_per_s", "initial flow rate (grains/s)"),
            ("peak_flow_rate_grains_per_s", "peak flow rate (grains/s)"),
            ("flow_rate_ratio", "peak / initial")]
    groups = tab.groupby(tab["aspect_ratio"].fillna(-1), sort=True)
    for ar, g in groups:
        lab = "L/d = ?" if ar == -1 else ("spheres" if ar == 1 else f"L/d = {ar:.3g}")
        for ax, (k, _) in zip(axes, keys):
            ax.plot(g["D_over_d_star"].astype(float), g[k].astype(float), "o-", label=lab)
    for ax, (_, yl) in zip(axes, keys):
        ax.set_xlabel("$D/d^*$")
        ax.set_ylabel(yl)
        ax.grid(alpha=0.3)
    axes[2].axhline(1.1, color="k", lw=0.8, ls="--")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    _atomic_savefig(fig, out_png)
    return [out_png, csv]


def report(run_dirs: Sequence[str | os.PathLike], out_dir: str | os.PathLike) -> list[Path]:
    """Overlay several runs: ``report_vs_mass``, ``report_vs_time``, ``report_rates`` (PNG +
    CSV each), per-run figures, and ``report_summary.csv``.  Returns the files written."""
    runs = [load_run(d) for d in run_dirs]
    if not runs:
        raise ValueError("report: no runs")
    # unique labels
    seen: dict[str, int] = {}
    for r in runs:
        n = seen.get(r.label, 0)
        seen[r.label] = n + 1
        if n:
            r.label = f"{r.label}_{n}"
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = plot_vs_mass(runs, out / "report_vs_mass.png")
    files += plot_vs_time(runs, out / "report_vs_time.png")
    if len(runs) > 1:
        for r in runs:
            files += plot_vs_mass([r], out / f"{r.label}_vs_mass.png")
            files += plot_vs_time([r], out / f"{r.label}_vs_time.png")
    files += plot_rates(runs, out / "report_rates.png")
    summ = out / "report_summary.csv"
    _atomic_csv(_summary_table(runs), summ)
    files.append(summ)
    return files
