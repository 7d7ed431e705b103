"""Campaign figures, each drawn under silowf's style (:mod:`silowf.styles`) in the formats asked for (PNG by
default; PDF, SVG) with the CSV of exactly what is plotted beside it.

- ``flow_curves``: flow rate (grains/s) against m/m_Dsilo per case, mean over repeats with a min–max band
  (one panel per L/d; cf. the paper's figure 5);
- ``flow_rates_vs_D``: initial flow rate, peak flow rate and their ratio against D/d*, one line per L/d
  (and silo diameter), mean ± standard deviation over repeats (paper figure 4);
- ``regime_map``: constant / increasing flow rate over (L/d, D_silo/D) (paper figure 8), the regime of a
  case being the majority of its repeats' classifications.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from .. import atomic, styles
from ..rundir import DISCHARGE_CSV
from .spec import Campaign
from .store import Store


_plt = styles.pyplot

#: axis labels (mathtext)
MASS_LABEL = r"$m/m_{D_\mathrm{silo}}$"
RATE_LABEL = r"$W$ (grains s$^{-1}$)"


def _save(fig, df: pd.DataFrame, out: Path, stem: str, formats=("png",)) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    csv = out / f"{stem}.csv"
    files = styles.save(fig, out / stem, formats)
    with atomic.atomic_path(csv) as tmp:
        df.to_csv(tmp, index=False, float_format="%.8g")
    return files + [csv]


def no_data(axes, message: str, at: int = 0) -> None:
    """The figure of a report with nothing to draw: ``message`` in the middle of panel ``at`` of ``axes`` (one
    Axes or an array of them), every panel's frame off."""
    panels = np.atleast_1d(axes).ravel()
    panels[at].text(0.5, 0.5, message, ha="center", va="center", transform=panels[at].transAxes)
    for ax in panels:
        ax.set_axis_off()


def _ld(x: float) -> str:
    return f"$L/d$ = {x:.3g}"


#: per-case columns copied from the first run of a case into every per-case table
CASE_KEYS = ("sweep", "label", "L_over_d", "silo_diameter_m", "D_over_d_star", "Dsilo_over_D")
#: the leading columns of every per-case table
CASE_COLUMNS = ["case_id", *CASE_KEYS]


def case_keys(case_id: str, runs: pd.DataFrame) -> dict:
    """The identifying columns of a case (``runs``: its rows of the summary table)."""
    first = runs.iloc[0]
    return {"case_id": case_id, **{k: first[k] for k in CASE_KEYS}}


def band(ax, c: pd.DataFrame, mean: str, lo: str, hi: str, label: str) -> None:
    """A case's mean curve against m/m_Dsilo with its lo–hi band in the same colour."""
    c = c.sort_values("m_over_mDsilo")
    line, = ax.plot(c["m_over_mDsilo"], c[mean], label=label)
    ax.fill_between(c["m_over_mDsilo"], c[lo], c[hi], color=line.get_color(), alpha=0.25, lw=0)


def case_label(c: pd.DataFrame, aspect: bool = False, tex: bool = False) -> str:
    """Legend text of one case's curve table: its sweep's name (cases of two sweeps may share orifice and
    silo, e.g. two fills), its orifice and silo-to-orifice ratio, and its L/d with ``aspect``; ``tex``:
    mathtext symbols."""
    D, Ds, ld = c["D_over_d_star"].iloc[0], c["Dsilo_over_D"].iloc[0], c["L_over_d"].iloc[0]
    if tex:
        text = rf"$D/d^*$ = {D:.3g}, $D_\mathrm{{silo}}/D$ = {Ds:.3g}"
    else:
        text = f"D/d* = {D:.3g}, D_silo/D = {Ds:.3g}"
    if aspect:
        text = f"{_ld(ld) if tex else f'L/d = {ld:.3g}'}, {text}"
    name = c["sweep"].iloc[0]
    return f"{name}: {text}" if isinstance(name, str) and name else text


def panels_by_aspect(plt, data: pd.DataFrame, cols: tuple[str, str, str], label, empty: str, ylabel: str,
                     title: str, under=None):
    """A figure with one panel per L/d of a :func:`case_curves` table: each case's mean curve with its band
    (cols = mean, lo, hi columns; legend label(case table)) against m/m_Dsilo, drawn as the silo empties
    (axis decreasing); under(ax, panel table) draws beneath the curves; ``empty`` is shown without data."""
    lds = sorted(data["L_over_d"].unique()) if len(data) else []
    n = max(1, len(lds))
    fig, axes = plt.subplots(1, n, figsize=(3.8 * n, 3.6), squeeze=False)
    if not lds:
        no_data(axes, empty)
    for ax, ld in zip(axes[0], lds):
        sub = data[data["L_over_d"] == ld]
        if under is not None:
            under(ax, sub)
        for _, c in sub.groupby("case_id", sort=False):
            band(ax, c, *cols, label(c))
        ax.set_title(_ld(ld))
        ax.set_xlabel(MASS_LABEL + " (decreasing)")
        ax.invert_xaxis()
        ax.legend()
    axes[0, 0].set_ylabel(ylabel)
    fig.suptitle(title)
    return fig


def discharge_column(column: str):
    """Reader of (m/m_Dsilo, column) from a run's discharge.csv, for :func:`case_curves`."""
    def read(run_dir: Path):
        d = pd.read_csv(run_dir / DISCHARGE_CSV, usecols=["m_over_mDsilo", column]).dropna()
        return d["m_over_mDsilo"].to_numpy(float), d[column].to_numpy(float)
    return read


def case_curves(store: Store, df: pd.DataFrame, read, n_grid: int = 200) -> pd.DataFrame:
    """A curve y(m/m_Dsilo) of each finished run (``read(run_dir) -> (x, y)``, e.g. :func:`discharge_column`),
    per case: the repeats interpolated on a common m/m_Dsilo grid (the range all repeats cover), mean,
    standard deviation, min and max."""
    fin = df[df["status"] == "finished"]
    records = []
    for case_id, g in fin.groupby("case_id", sort=False):
        curves = []
        for rid in g["run_id"]:
            try:
                x, y = read(store.run_dir(rid))
            except (OSError, ValueError, KeyError):
                continue
            ok = np.isfinite(x) & np.isfinite(y)
            if ok.sum() < 2:
                continue
            curves.append((x[ok], y[ok]))
        if not curves:
            continue
        lo = max(float(np.nanmin(m)) for m, _ in curves)
        hi = min(float(np.nanmax(m)) for m, _ in curves)
        if not hi > lo:
            continue
        grid = np.linspace(lo, hi, n_grid)
        ys = []
        for m, q in curves:
            order = np.argsort(m)
            ys.append(np.interp(grid, m[order], q[order]))
        ys = np.array(ys)
        keys = case_keys(case_id, g)
        for k, x in enumerate(grid):
            records.append({**keys, "n_repeats": len(ys), "m_over_mDsilo": x, "mean": ys[:, k].mean(),
                            "std": ys[:, k].std(ddof=1) if len(ys) > 1 else 0.0,
                            "min": ys[:, k].min(), "max": ys[:, k].max()})
    return pd.DataFrame(records, columns=CASE_COLUMNS + ["n_repeats", "m_over_mDsilo", "mean", "std", "min", "max"])


def flow_curves(campaign: Campaign, store: Store, df: pd.DataFrame, out: Path, n_grid: int = 200,
                formats=("png",)) -> list[Path]:
    """Q(m/m_Dsilo) per case: repeats interpolated on a common m/m_Dsilo grid, mean and min–max band."""
    plt = _plt()
    data = case_curves(store, df, discharge_column("flow_rate_grains_per_s"), n_grid).rename(
        columns={s: f"flow_{s}_grains_per_s" for s in ("mean", "std", "min", "max")})
    fig = panels_by_aspect(
        plt, data, ("flow_mean_grains_per_s", "flow_min_grains_per_s", "flow_max_grains_per_s"),
        lambda c: f"{case_label(c, tex=True)} ($n$ = {c['n_repeats'].iloc[0]})", "no finished runs",
        RATE_LABEL, f"campaign {campaign.name}: flow rate, mean over repeats (band: min–max)")
    return _save(fig, data, out, "flow_curves", formats)


def _agg(df: pd.DataFrame, col: str) -> tuple[float, float, int]:
    v = pd.to_numeric(df[col], errors="coerce").dropna().to_numpy(float)
    if not v.size:
        return math.nan, math.nan, 0
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0, int(v.size)


def rates_table(df: pd.DataFrame) -> pd.DataFrame:
    fin = df[df["status"] == "finished"]
    rec = []
    for case_id, g in fin.groupby("case_id", sort=False):
        r = case_keys(case_id, g)
        for col, key in (("initial_flow_rate_grains_per_s", "initial"), ("peak_flow_rate_grains_per_s", "peak"),
                         ("flow_rate_ratio", "ratio")):
            m, s, n = _agg(g, col)
            r[f"{key}_mean"], r[f"{key}_std"], r[f"{key}_n"] = m, s, n
        rec.append(r)
    cols = CASE_COLUMNS + [f"{k}_{s}" for k in ("initial", "peak", "ratio") for s in ("mean", "std", "n")]
    return pd.DataFrame(rec, columns=cols).sort_values(["L_over_d", "silo_diameter_m", "D_over_d_star"])


def flow_rates_vs_D(campaign: Campaign, df: pd.DataFrame, out: Path, formats=("png",)) -> list[Path]:
    """Initial and peak flow rate (left) and their ratio (right) against D/d*, one colour per L/d (and
    silo), mean ± sd over repeats; one panel saying so when no run finished."""
    plt = _plt()
    data = rates_table(df)
    groups = list(data.groupby(["L_over_d", "silo_diameter_m"], sort=True)) if len(data) else []
    title = f"campaign {campaign.name}: flow rates vs orifice size (mean ± sd over repeats)"
    if not groups:
        fig, ax = plt.subplots(figsize=(4.0, 2.4))
        no_data(ax, "no finished runs")
        fig.suptitle(title)
        return _save(fig, data, out, "flow_rates_vs_D", formats)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(7.6, 3.4))
    many_silos = data["silo_diameter_m"].nunique() > 1
    for (ld, dsilo), g in groups:
        lab = _ld(ld) + (rf", $D_\mathrm{{silo}}$ = {dsilo * 1e3:.3g} mm" if many_silos else "")
        ls = "-" if len(g) > 1 else "none"
        e = a1.errorbar(g["D_over_d_star"], g["initial_mean"], yerr=g["initial_std"], marker="o", ls=ls,
                        label=f"{lab}: initial")
        a1.errorbar(g["D_over_d_star"], g["peak_mean"], yerr=g["peak_std"], marker="^", mfc="none", ls=ls,
                    color=e[0].get_color(), label=f"{lab}: peak")
        a2.errorbar(g["D_over_d_star"], g["ratio_mean"], yerr=g["ratio_std"], marker="o", ls=ls,
                    color=e[0].get_color(), label=lab)
    a2.axhline(1.0, color="0.5", lw=0.8, ls="--", label="constant flow rate")
    a1.set_ylabel(RATE_LABEL)
    a2.set_ylabel(r"$W_\mathrm{peak}/W_\mathrm{initial}$")
    for ax in (a1, a2):
        ax.set_xlabel("$D/d^*$")
        ax.legend()
    fig.suptitle(title)
    return _save(fig, data, out, "flow_rates_vs_D", formats)


def regime_table(df: pd.DataFrame) -> pd.DataFrame:
    fin = df[df["status"] == "finished"]
    rec = []
    for case_id, g in fin.groupby("case_id", sort=False):
        cls = [c for c in g["flow_rate_classification"] if isinstance(c, str)]
        n_inc = sum(c == "increasing" for c in cls)
        n_con = sum(c == "constant" for c in cls)
        regime = ("increasing" if n_inc > n_con else "constant" if n_con > n_inc else
                  ("mixed" if n_inc else "undetermined"))
        rec.append({**case_keys(case_id, g), "n_runs": len(g), "n_increasing": n_inc, "n_constant": n_con,
                    "ratio_mean": _agg(g, "flow_rate_ratio")[0], "regime": regime})
    return pd.DataFrame(rec, columns=CASE_COLUMNS + ["n_runs", "n_increasing", "n_constant", "ratio_mean", "regime"])


def plot_regimes(data: pd.DataFrame, title: str):
    """Figure of the cases' ``regime`` column in the (L/d, D_silo/D) plane (the paper's figure 8)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(4.6, 3.8))
    style = {"constant": dict(marker="o", mfc="none", mec="k", ls="none", label="constant"),
             "increasing": dict(marker="x", color="tab:red", ls="none", label="increasing"),
             "decreasing": dict(marker="v", mfc="none", mec="tab:blue", ls="none", label="decreasing"),
             "mixed": dict(marker="s", mfc="none", mec="tab:orange", ls="none", label="mixed repeats"),
             "undetermined": dict(marker=".", color="0.6", ls="none", label="undetermined")}
    for reg, st in style.items():
        sub = data[data["regime"] == reg]
        if len(sub):
            ax.plot(sub["L_over_d"], sub["Dsilo_over_D"], ms=8, **st)
    if not len(data):
        no_data(ax, "no finished runs")
    else:
        ax.legend()
    ax.set_xlabel("$L/d$")
    ax.set_ylabel(r"$D_\mathrm{silo}/D$")
    ax.set_title(title)
    return fig


def regime_map(campaign: Campaign, df: pd.DataFrame, out: Path, formats=("png",)) -> list[Path]:
    data = regime_table(df)
    return _save(plot_regimes(data, f"campaign {campaign.name}: flow-rate regime"), data, out, "regime_map",
                 formats)


def make_all(campaign: Campaign, store: Store, df: pd.DataFrame, out: Path, formats=("png",)) -> list[Path]:
    """The three figures above, under silowf's style, in ``formats``."""
    with styles.style():
        files = []
        files += flow_curves(campaign, store, df, out, formats=formats)
        files += flow_rates_vs_D(campaign, df, out, formats)
        files += regime_map(campaign, df, out, formats)
    return files
