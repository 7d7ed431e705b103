"""The study's secondary flow-rate ratios in fixed bands of m/m_Dsilo (the primary trend test is the generic
:mod:`silowf.campaign.trend`, ``trend.csv``):

- ``flow_trend``: late / early flow rate per run — the mean flow rate at 0.35 ≤ m/m_Dsilo ≤ 0.55 (before the
  final drop) divided by the mean over the first 0.2 of m/m_Dsilo after the opening (see
  :func:`late_over_early`) — against D_silo/D, mean ± sd over the repeats of each case. Averages over
  hundreds of grains, so unlike peak/initial (the maximum of a noisy curve) it is not biased upwards by
  the flow-rate noise; ``regime_trend``: the regime map (the paper's figure 8) from it, each case
  increasing / constant / decreasing / undetermined by its mean and standard error
  (:data:`silowf.campaign.trend.TREND_BAND`); ``late_over_fixed_*`` / ``regime_fixed`` in the same CSV: the
  same with the early band fixed at 0.8 ≤ m/m_Dsilo ≤ 1.0 (further from the opening transient; needs a fill
  above one silo diameter), and likewise ``_mid`` (0.55–0.75) and ``_upper`` (1.4–1.8; a fill of two silo
  diameters), see :data:`TREND_BANDS`;
- ``flow_bands.csv``: each case's mean flow rate in fixed bands of m/m_Dsilo (:data:`FLOW_BANDS`), to
  compare a tall fill's steady rate with a short fill's late rate in the same silo.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from ... import atomic
from ...campaign.figures import CASE_COLUMNS, _ld, _plt, _save, case_keys, no_data, plot_regimes
from ...campaign.store import Store
from ...campaign.trend import (EARLY_OFFSET, EARLY_WIDTH, LATE_WINDOW, TREND_BAND, finite_values, flow_vs_mass,
                               ratio_or_nan)
from .. import ReportInput


def late_over_early(m: np.ndarray, q: np.ndarray) -> float:
    """Mean flow rate q over LATE_WINDOW of m/m_Dsilo (m) divided by the mean over the early band; for a low
    fill the early band is cut where the late band begins; NaN when the run does not cover the late band (a
    discharge stopped early) or less than half of the early band is left (a fill too low)."""
    if len(m) < 10:
        return math.nan
    top = float(m.max())
    l_lo, l_hi = LATE_WINDOW
    e_hi = top - EARLY_OFFSET
    e_lo = max(e_hi - EARLY_WIDTH, l_hi)
    if e_hi - e_lo < 0.5 * EARLY_WIDTH or m.min() > l_lo:
        return math.nan
    early, late = q[(m >= e_lo) & (m <= e_hi)], q[(m >= l_lo) & (m <= l_hi)]
    return ratio_or_nan(float(late.mean()), float(early.mean())) if early.size and late.size else math.nan


def trend_regime(values: np.ndarray) -> tuple[float, str]:
    """(standard error of the mean, regime) of one case's late/early values (see TREND_BAND)."""
    v = np.asarray(values, float)
    if v.size < 2:
        return math.nan, "undetermined"
    m, se = float(v.mean()), float(v.std(ddof=1) / math.sqrt(v.size))
    if abs(m - 1.0) > max(2 * se, TREND_BAND):
        return se, "increasing" if m > 1.0 else "decreasing"
    if abs(m - 1.0) + 2 * se <= TREND_BAND:
        return se, "constant"
    return se, "undetermined"


#: bands of m/m_Dsilo at which ``flow_bands.csv`` gives each case's mean flow rate: two of a tall fill (after
#: its opening transient), two of a fill of two silo diameters, and those of a fill of about one silo
#: diameter down to the final drop (0.15–0.35) — read across cases, the paper's figure 5 at fixed abscissae
FLOW_BANDS = ((3.0, 3.4), (2.2, 2.6), (1.4, 1.8), (1.0, 1.4), (0.8, 1.0), (0.55, 0.75), (0.35, 0.55), (0.15, 0.35))
#: reference bands of the late band's ratios in ``flow_trend.csv`` (late_over_<name>_mean, _se, regime_<name>):
#: ``fixed`` far enough from the opening of a fill above one silo diameter, ``mid`` right before the late band
#: (a fill of about one silo diameter after its opening transient), ``upper`` the upper half of a fill of two
#: silo diameters (after a slow start of long rods)
TREND_BANDS = {"fixed": (0.8, 1.0), "mid": (0.55, 0.75), "upper": (1.4, 1.8)}


def band_rate(m: np.ndarray, q: np.ndarray, lo: float, hi: float) -> float:
    """Mean flow rate q over lo ≤ m/m_Dsilo ≤ hi, NaN when the discharge does not span the band or the band
    lies in its first EARLY_OFFSET of m/m_Dsilo (the opening)."""
    if not len(m) or m.min() > lo or m.max() - EARLY_OFFSET < hi:
        return math.nan
    sel = (m >= lo) & (m <= hi)
    return float(q[sel].mean()) if sel.any() else math.nan


def _case_flows(store: Store, runs: pd.DataFrame) -> list[tuple[np.ndarray, np.ndarray]]:
    """flow_vs_mass of each run of a case that has a readable discharge.csv."""
    out = []
    for rid in runs["run_id"]:
        try:
            out.append(flow_vs_mass(store.run_dir(rid)))
        except (OSError, ValueError, KeyError):
            continue
    return out


def flow_bands(store: Store, df: pd.DataFrame, out: Path) -> Path:
    """``flow_bands.csv``: per case and FLOW_BANDS band, the mean, sd and number of its runs' band rates."""
    rec = []
    for case_id, g in df[df["status"] == "finished"].groupby("case_id", sort=False):
        keys, flows = case_keys(case_id, g), _case_flows(store, g)
        for lo, hi in FLOW_BANDS:
            v = finite_values(band_rate(m, q, lo, hi) for m, q in flows)
            if v.size:
                rec.append({**keys, "m_lo": lo, "m_hi": hi, "n_runs": v.size, "rate_mean_grains_per_s": v.mean(),
                            "rate_std_grains_per_s": v.std(ddof=1) if v.size > 1 else math.nan})
    path = out / "flow_bands.csv"
    out.mkdir(parents=True, exist_ok=True)
    with atomic.atomic_path(path) as tmp:
        table = pd.DataFrame(rec, columns=CASE_COLUMNS + ["m_lo", "m_hi", "n_runs", "rate_mean_grains_per_s",
                                                          "rate_std_grains_per_s"])
        table.to_csv(tmp, index=False, float_format="%.8g")
    return path


def flow_trend(inp: ReportInput) -> list[Path]:
    campaign, store, df, out, formats = inp.campaign, inp.store, inp.table, inp.out_dir, inp.formats
    plt = _plt()
    fin = df[df["status"] == "finished"]
    rec = []
    for case_id, g in fin.groupby("case_id", sort=False):
        flows = _case_flows(store, g)
        v = finite_values(late_over_early(m, q) for m, q in flows)
        if not v.size:
            continue  # no run of the case covers both bands (a short discharge or a low fill)
        se, regime = trend_regime(v)
        row = {**case_keys(case_id, g), "n_runs": len(v), "late_over_early_mean": v.mean(),
               "late_over_early_std": v.std(ddof=1) if v.size > 1 else math.nan,
               "late_over_early_se": se, "regime": regime,
               "late_over_early_values": " ".join(f"{x:.4f}" for x in v)}
        for name, ref in TREND_BANDS.items():
            w = finite_values(ratio_or_nan(band_rate(m, q, *LATE_WINDOW), band_rate(m, q, *ref)) for m, q in flows)
            se_w, regime_w = trend_regime(w)
            row.update({f"late_over_{name}_mean": w.mean() if w.size else math.nan,
                        f"late_over_{name}_se": se_w, f"regime_{name}": regime_w})
        rec.append(row)
    data = pd.DataFrame(rec, columns=CASE_COLUMNS + ["n_runs", "late_over_early_mean", "late_over_early_std",
                                                     "late_over_early_se", "regime", "late_over_early_values"]
                        + [f"{k}_{name}{s}" for name in TREND_BANDS
                           for k, s in (("late_over", "_mean"), ("late_over", "_se"), ("regime", ""))])
    fig, ax = plt.subplots(figsize=(4.8, 3.6))
    for ld, g in data.groupby("L_over_d", sort=True):
        g = g.sort_values("Dsilo_over_D")
        ax.errorbar(g["Dsilo_over_D"], g["late_over_early_mean"], yerr=g["late_over_early_std"].fillna(0),
                    marker="o", capsize=2, ls="none", label=_ld(ld))
    if len(data):
        ax.axhline(1.0, color="0.6", lw=0.8, ls="--", label="constant flow rate")
        ax.legend()
    else:
        no_data(ax, "no run covers both bands")
    ax.set_xlabel(r"$D_\mathrm{silo}/D$")
    ax.set_ylabel(r"$W_\mathrm{late}/W_\mathrm{early}$")
    ax.set_title(f"campaign {campaign.name}: flow-rate trend (mean ± sd over repeats)")
    files = _save(fig, data, out, "flow_trend", formats)
    title = f"campaign {campaign.name}: regime from late/early (± {TREND_BAND:.0%}, 2 standard errors)"
    return files + _save(plot_regimes(data, title), data, out, "regime_trend", formats) + [flow_bands(store, df, out)]

