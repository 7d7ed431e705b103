"""Discharge figures (paper figs 2, 3, 4 and 5), each written in the formats asked for (PNG by default;
PDF, SVG) under silowf's style (:mod:`silowf.styles`) plus the CSV behind it.

x axis convention for "versus mass" figures: the paper plots against the mass ``m`` in the silo;
here ``m/m_Dsilo`` is drawn **decreasing to the right** (the axis is inverted), so the discharge
proceeds from left to right as in the time plots.  Axis labels say so.

Files written by :func:`plot_run` (prefix ``<name>_``) and :func:`report`:

* ``*_vs_mass.png`` / ``.csv``: flow rate W (grains/s, top) and ``F_b/W_Dsilo`` (bottom) vs
  ``m/m_Dsilo`` (paper figs 2, 5);
* ``*_vs_time.png`` / ``.csv``: the same vs time since the opening (paper fig 3c,d);
* ``report_rates.png`` / ``.csv``, in :func:`report` only: for several runs, initial and peak flow rate
  (left) and their ratio with the classification threshold (right) vs ``D/d*``, one colour per ``L/d``
  (paper fig 4); for one run, its flow rate against time with the initial flow rate over its window and
  its noise band (± the Poisson noise estimate), the steady interval, the peak and the threshold;
* ``report_summary.csv``: one row per run;
* ``<name>_fields_rz.png``, in :func:`report` only, for a run with ``fields.h5`` (``silowf fields``): the
  paper's figure 7 of its snapshots (:func:`cg.plot.figure7`), lengths in d* or metres (``units``).

The CSVs are long tables: one row per (run, sample) with the run label and its parameters, so
the figure can be redrawn from them alone.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pandas as pd

from silowf import styles
from silowf.jsonfile import number, read_object_if_present
from silowf.resolved import RunMeta, load_run_meta
from silowf.rundir import DISCHARGE_CSV, RESOLVED_NAME, SUMMARY

__all__ = ["RunData", "load_run", "plot_run", "plot_vs_mass", "plot_vs_time", "report"]

MASS_XLABEL = r"mass in the silo $m/m_{D_\mathrm{silo}}$ (decreasing: the discharge runs left to right)"
TIME_XLABEL = r"time since the opening $t - t_\mathrm{open}$ (s)"
RATE_YLABEL = r"flow rate $W$ (grains s$^{-1}$)"
FB_YLABEL = r"basal force $F_b/W_{D_\mathrm{silo}}$"


class RunData:
    """What the figures need from one run directory: its discharge table, its grains and orifice (``scene``,
    from ``scene.resolved.json``) and ``meta``, its row of ``report_summary.csv`` (those and summary.json's
    values)."""

    def __init__(self, label: str, table: pd.DataFrame, scene: RunMeta, meta: dict[str, Any],
                 path: Path | None = None):
        self.label = label
        self.table = table
        self.scene = scene
        self.meta = meta
        self.path = path  #: the run directory

    @property
    def title(self) -> str:
        s = self.scene
        parts = []
        if s.d_star_m is not None:
            parts.append(f"$d^*$ = {s.d_star_m * 1e3:.3g} mm")
        if s.D_over_d_star is not None:
            parts.append(f"$D/d^*$ = {s.D_over_d_star:.3g}")
        if s.aspect_ratio is not None:
            parts.append(f"$L/d$ = {s.aspect_ratio:.3g}")
        return ", ".join(parts)

    @property
    def heading(self) -> str:
        """Figure title: the run's name and its parameters."""
        return f"{self.label}: {self.title}" if self.title else self.label

    @property
    def short(self) -> str:
        s = self.scene
        bits = []
        if s.aspect_ratio is not None:
            bits.append(f"$L/d$ = {s.aspect_ratio:.3g}")
        if s.D_over_d_star is not None:
            bits.append(f"$D/d^*$ = {s.D_over_d_star:.3g}")
        return ", ".join(bits) or self.label


def load_run(run_dir: str | os.PathLike) -> RunData:
    """Read ``discharge.csv``, ``summary.json`` and ``scene.resolved.json`` of a run (each checked:
    InputError naming the file; the two JSON files may be partial or absent, as an imported run's)."""
    from silowf.discharge import read_discharge_csv

    run_dir = Path(run_dir)
    table = read_discharge_csv(run_dir / DISCHARGE_CSV)
    sp = run_dir / SUMMARY
    summary = read_object_if_present(sp, "a run summary") or {}
    res = load_run_meta(run_dir / RESOLVED_NAME)
    window = summary.get("initial_window")
    meta = {
        "run": run_dir.name,
        "d_star_m": res.d_star_m,
        "D_over_d_star": res.D_over_d_star,
        "aspect_ratio": res.aspect_ratio,
        "shape": res.shape,
        "n_grains_inserted": summary.get("n_grains_inserted"),
        **{k: number(summary, k, sp) for k in ("m_Dsilo_kg", "W_Dsilo_N", "initial_flow_rate_grains_per_s",
                                               "peak_flow_rate_grains_per_s", "flow_rate_ratio")},
        "flow_rate_classification": summary.get("flow_rate_classification"),
        "status": summary.get("status"),
        **{k: number(summary, k, sp) for k in ("increasing_threshold", "relative_noise_estimate", "peak_time_s",
                                               "open_time_s")},
        "initial_window": window if isinstance(window, dict) else {},
        "steady_interval_s": summary.get("steady_interval_s"),
    }
    return RunData(run_dir.name, table, res, meta, run_dir)


def _t_since_open(df: pd.DataFrame) -> np.ndarray:
    if "t_since_open_s" in df.columns:
        return df["t_since_open_s"].to_numpy()
    return (df["time_s"] - df["time_s"].iloc[0]).to_numpy()


def _open_offset_s(df: pd.DataFrame) -> float:
    """Simulated time of the opening [s] (absolute times in summary.json → time since the opening)."""
    return float(df["time_s"].iloc[0] - _t_since_open(df)[0]) if "time_s" in df.columns else 0.0


def _curve_table(runs: Sequence[RunData]) -> pd.DataFrame:
    rows = []
    for r in runs:
        df = r.table
        part = pd.DataFrame({
            "run": r.label,
            "D_over_d_star": r.scene.D_over_d_star,
            "aspect_ratio": r.scene.aspect_ratio,
            "d_star_m": r.scene.d_star_m,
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


def _title(runs: Sequence[RunData]) -> str:
    if len(runs) == 1:
        return runs[0].heading
    common = {}
    for key, fmt in (("d_star_m", "$d^*$ = {:.3g} mm"), ("aspect_ratio", "$L/d$ = {:.3g}"),
                     ("D_over_d_star", "$D/d^*$ = {:.3g}")):
        vals = {getattr(r.scene, key) for r in runs}
        if len(vals) == 1 and None not in vals:
            v = vals.pop()
            common[key] = fmt.format(v * 1e3 if key == "d_star_m" else v)
    return f"{len(runs)} runs" + (": " + ", ".join(common.values()) if common else "")


def _plot_two_panel(runs: Sequence[RunData], x: str, base: Path, xlabel: str, invert: bool,
                    formats: Sequence[str]) -> list[Path]:
    plt = styles.pyplot()
    with styles.style():
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(5.2, 5.2), sharex=True)
        for r in runs:
            df = r.table
            xv = _t_since_open(df) if x == "t" else df["m_over_mDsilo"].to_numpy()
            label = r.short if len(runs) > 1 else None
            a1.plot(xv, df["flow_rate_grains_per_s"].to_numpy(), label=label)
            a2.plot(xv, df["Fb_over_WDsilo"].to_numpy(), label=label)
        a1.set_ylabel(RATE_YLABEL)
        a2.set_ylabel(FB_YLABEL)
        a2.set_xlabel(xlabel)
        if invert:
            a2.invert_xaxis()
        for a, col in ((a1, "flow_rate_grains_per_s"), (a2, "Fb_over_WDsilo")):
            top = np.nanmax([np.nanmax(r.table[col].to_numpy(dtype=float), initial=0.0) for r in runs])
            a.set_ylim(0, 1.12 * top if np.isfinite(top) and top > 0 else 1.0)
        if len(runs) > 1:
            a1.legend()
        fig.suptitle(_title(runs))
        return styles.save(fig, base, formats)


def _figure(runs: Sequence[RunData], base: Path, x: str, formats: Sequence[str]) -> list[Path]:
    base.parent.mkdir(parents=True, exist_ok=True)
    csv = base.with_name(base.name + ".csv")
    _atomic_csv(_curve_table(runs), csv)
    xlabel, invert = (TIME_XLABEL, False) if x == "t" else (MASS_XLABEL, True)
    return _plot_two_panel(runs, x, base, xlabel, invert, formats) + [csv]


def _base(out: str | os.PathLike) -> Path:
    """``out`` without a figure suffix (``report_vs_mass.png`` → ``report_vs_mass``)."""
    out = Path(out)
    return out.with_suffix("") if out.suffix.lstrip(".") in styles.FORMATS else out


def plot_vs_mass(runs: Sequence[RunData], out: str | os.PathLike, formats: Sequence[str] = ("png",)) -> list[Path]:
    """Flow rate and F_b/W_Dsilo vs m/m_Dsilo (paper figs 2 and 5); writes the figure + CSV."""
    return _figure(runs, _base(out), "m", formats)


def plot_vs_time(runs: Sequence[RunData], out: str | os.PathLike, formats: Sequence[str] = ("png",)) -> list[Path]:
    """Flow rate and F_b/W_Dsilo vs time since opening (paper fig 3c,d); writes the figure + CSV."""
    return _figure(runs, _base(out), "t", formats)


def plot_run(run_dir: str | os.PathLike, out_dir: str | os.PathLike | None = None,
             formats: Sequence[str] = ("png",)) -> list[Path]:
    """Both figures for one run (default ``RUN_DIR/plots``)."""
    from silowf.rundir import PLOT_DIR

    run = load_run(run_dir)
    out = Path(out_dir) if out_dir is not None else Path(run_dir) / PLOT_DIR
    out.mkdir(parents=True, exist_ok=True)
    files = plot_vs_mass([run], out / f"{run.label}_vs_mass", formats)
    files += plot_vs_time([run], out / f"{run.label}_vs_time", formats)
    return files


def _summary_table(runs: Sequence[RunData]) -> pd.DataFrame:
    rows = []
    for r in runs:
        m = {k: v for k, v in r.meta.items() if not isinstance(v, (dict, list))}
        qi, qp = m.get("initial_flow_rate_grains_per_s"), m.get("peak_flow_rate_grains_per_s")
        if m.get("flow_rate_ratio") is None and qi and qp:
            m["flow_rate_ratio"] = qp / qi
        rows.append(m)
    return pd.DataFrame(rows)


RATE_COLUMNS = ["run", "aspect_ratio", "D_over_d_star", "initial_flow_rate_grains_per_s",
                "peak_flow_rate_grains_per_s", "flow_rate_ratio", "flow_rate_classification", "increasing_threshold"]


def _ld_label(ar: float) -> str:
    return "$L/d$ = ?" if ar == -1 else ("spheres" if ar == 1 else f"$L/d$ = {ar:.3g}")


def _rates_many(tab: pd.DataFrame, base: Path, formats: Sequence[str]) -> list[Path]:
    """Initial and peak flow rate (left) and their ratio (right) vs D/d*, one colour per L/d."""
    plt = styles.pyplot()
    with styles.style():
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(7.2, 3.2))
        for ar, g in tab.groupby(tab["aspect_ratio"].fillna(-1), sort=True):
            ls = "-" if len(g) > 1 else "none"
            x = g["D_over_d_star"].astype(float)
            line, = a1.plot(x, g["initial_flow_rate_grains_per_s"].astype(float), marker="o", ls=ls,
                            label=f"{_ld_label(ar)}: initial")
            a1.plot(x, g["peak_flow_rate_grains_per_s"].astype(float), marker="^", mfc="none", ls=ls,
                    color=line.get_color(), label=f"{_ld_label(ar)}: peak")
            a2.plot(x, g["flow_rate_ratio"].astype(float), marker="o", ls=ls, color=line.get_color(),
                    label=_ld_label(ar))
        thr = pd.to_numeric(tab["increasing_threshold"], errors="coerce").dropna()
        if len(thr):
            a2.axhline(float(thr.iloc[0]), color="0.4", lw=0.9, ls="--",
                       label=f"increasing above {float(thr.iloc[0]):g}")
        a1.set_ylabel(r"flow rate $W$ (grains s$^{-1}$)")
        a2.set_ylabel(r"$W_\mathrm{peak}/W_\mathrm{initial}$")
        for a in (a1, a2):
            a.set_xlabel("$D/d^*$")
            a.legend()
        fig.suptitle(f"{len(tab)} runs: initial and peak flow rates")
        return styles.save(fig, base, formats)


def _rates_one(run: RunData, base: Path, formats: Sequence[str]) -> list[Path]:
    """One run: W(t) with the initial rate over its window and its noise band, the steady interval, the
    peak and the classification threshold."""
    plt = styles.pyplot()
    m, df = run.meta, run.table
    off = _open_offset_s(df)
    with styles.style():
        fig, ax = plt.subplots(figsize=(5.2, 3.2))
        ax.plot(_t_since_open(df), df["flow_rate_grains_per_s"].to_numpy(), color="0.25", lw=1.0,
                label="flow rate $W(t)$")
        steady = m.get("steady_interval_s")
        if isinstance(steady, list) and len(steady) == 2 and all(isinstance(v, (int, float)) for v in steady):
            ax.axvspan(steady[0] - off, steady[1] - off, color="0.9", lw=0, zorder=0, label="steady interval")
        qi, qp = m.get("initial_flow_rate_grains_per_s"), m.get("peak_flow_rate_grains_per_s")
        win = m.get("initial_window") or {}
        t0, t1 = win.get("t0_s"), win.get("t1_s")
        if qi is not None and isinstance(t0, (int, float)) and isinstance(t1, (int, float)):
            noise = (m.get("relative_noise_estimate") or 0.0) * qi
            ax.fill_between([t0 - off, t1 - off], qi - noise, qi + noise, color="tab:blue", alpha=0.3, lw=0,
                            label=r"$W_\mathrm{initial}$ ± noise")
            ax.plot([t0 - off, t1 - off], [qi, qi], color="tab:blue", lw=2.0)
            thr = m.get("increasing_threshold")
            if thr is not None:
                ax.axhline(thr * qi, color="tab:blue", lw=0.9, ls="--",
                           label=rf"{thr:g} $W_\mathrm{{initial}}$ (increasing above)")
        if qp is not None and m.get("peak_time_s") is not None:
            ax.plot([m["peak_time_s"] - off], [qp], marker="^", color="tab:red", ls="none",
                    label=r"$W_\mathrm{peak}$" + (f" (ratio {m['flow_rate_ratio']:.2f}, "
                                                   f"{m.get('flow_rate_classification')})"
                                                   if m.get("flow_rate_ratio") is not None else ""))
        ax.set_xlabel(TIME_XLABEL)
        ax.set_ylabel(RATE_YLABEL)
        top = np.nanmax(df["flow_rate_grains_per_s"].to_numpy(dtype=float), initial=0.0)
        ax.set_ylim(0, 1.15 * top if np.isfinite(top) and top > 0 else 1.0)
        ax.legend(loc="upper right", frameon=True, framealpha=0.9, edgecolor="none")
        fig.suptitle(run.heading)
        return styles.save(fig, base, formats)


def plot_rates(runs: Sequence[RunData], out: str | os.PathLike, formats: Sequence[str] = ("png",)) -> list[Path]:
    """Initial and peak flow rates (paper fig 4; one run: its flow rate and how they were measured)."""
    base = _base(out)
    base.parent.mkdir(parents=True, exist_ok=True)
    tab = _summary_table(runs).reindex(columns=RATE_COLUMNS).sort_values(["aspect_ratio", "D_over_d_star"],
                                                                         na_position="last")
    csv = base.with_name(base.name + ".csv")
    _atomic_csv(tab, csv)
    figs = _rates_one(runs[0], base, formats) if len(runs) == 1 else _rates_many(tab, base, formats)
    return figs + [csv]


#: length units of the fields figure: metres or d*
UNITS = ("dstar", "m")


def plot_fields(run: RunData, out: Path, units: str = "dstar", formats: Sequence[str] = ("png",)) -> list[Path]:
    """The fields figure of a run with ``fields.h5`` (none otherwise), titled with the run."""
    from cg.plot import plot_fields_file
    from silowf.rundir import FIELDS_H5, FIELDS_PLOT

    if run.path is None or not (run.path / FIELDS_H5).is_file():
        return []
    d_star = run.scene.d_star_m if units == "dstar" else None
    return plot_fields_file(run.path / FIELDS_H5, out / f"{run.label}_{Path(FIELDS_PLOT).stem}", d_star_m=d_star,
                            suptitle=run.heading, formats=formats)


def report(run_dirs: Sequence[str | os.PathLike], out_dir: str | os.PathLike,
           formats: Sequence[str] = ("png",), units: str = "dstar") -> list[Path]:
    """Overlay several runs: ``report_vs_mass``, ``report_vs_time``, ``report_rates`` (each figure in
    ``formats`` + CSV), per-run figures, the fields figure of each run that has one (lengths in ``units``)
    and ``report_summary.csv``.  Returns the files written."""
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
    files = plot_vs_mass(runs, out / "report_vs_mass", formats)
    files += plot_vs_time(runs, out / "report_vs_time", formats)
    if len(runs) > 1:
        for r in runs:
            files += plot_vs_mass([r], out / f"{r.label}_vs_mass", formats)
            files += plot_vs_time([r], out / f"{r.label}_vs_time", formats)
    files += plot_rates(runs, out / "report_rates", formats)
    for r in runs:
        files += plot_fields(r, out, units, formats)
    summ = out / "report_summary.csv"
    _atomic_csv(_summary_table(runs), summ)
    files.append(summ)
    return files
