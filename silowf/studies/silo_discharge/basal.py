"""The bulk response of the silo:

- ``basal_force``: F_b / W_Dsilo against m / m_Dsilo per case (mean over repeats, min–max band) with the
  hydrostatic line F_b = m g, and per case the ratio of the basal force to the weight in the silo early in
  the discharge (the Janssen screening; 1 = no wall support);
- ``packing_vs_aspect``: settled packing fraction against L/d (mean ± sd over the runs of each L/d and silo).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from ...campaign.figures import (_agg, _plt, _save, case_curves, case_label, discharge_column, no_data,
                                 panels_by_aspect)
from ...campaign.store import Store
from ...rundir import DISCHARGE_CSV
from .. import ReportInput

#: the part of the discharge used for the basal-force / weight ratio: m/m_0 from 0.9 down to 0.6 (after the
#: opening transient, before the heap empties)
EARLY_DISCHARGE = (0.6, 0.9)


def _early_weight_ratio(store: Store, run_id: str) -> float:
    """Mean F_b / (m g) over the early discharge (m/m_0 in EARLY_DISCHARGE); NaN without a basal force."""
    try:
        d = pd.read_csv(store.run_dir(run_id) / DISCHARGE_CSV, usecols=["m_over_mDsilo", "Fb_over_WDsilo"])
    except (OSError, ValueError):
        return math.nan
    d = d.dropna()
    if len(d) < 2:
        return math.nan
    m = d["m_over_mDsilo"].to_numpy(float)
    m0 = m.max()
    sel = (m >= EARLY_DISCHARGE[0] * m0) & (m <= EARLY_DISCHARGE[1] * m0) & (m > 0)
    if not sel.any():
        return math.nan
    return float(np.mean(d["Fb_over_WDsilo"].to_numpy(float)[sel] / m[sel]))


def basal_force(inp: ReportInput) -> list[Path]:
    campaign, store, df, out, formats = inp.campaign, inp.store, inp.table, inp.out_dir, inp.formats
    plt = _plt()
    data = case_curves(store, df, discharge_column("Fb_over_WDsilo"))
    fin = df[df["status"] == "finished"]
    ratio = {}
    for case_id, g in fin.groupby("case_id", sort=False):
        v = np.array([_early_weight_ratio(store, rid) for rid in g["run_id"]])
        v = v[np.isfinite(v)]
        ratio[case_id] = (v.mean(), v.std(ddof=1) if v.size > 1 else 0.0) if v.size else (math.nan, math.nan)
    data["Fb_over_weight_early_mean"] = data["case_id"].map(lambda c: ratio.get(c, (math.nan,))[0])
    data["Fb_over_weight_early_std"] = data["case_id"].map(lambda c: ratio.get(c, (math.nan, math.nan))[1])

    def weight_line(ax, sub):
        top = float(sub["m_over_mDsilo"].max())
        ax.plot([0, top], [0, top], color="0.6", lw=0.8, ls="--", label="column weight $mg$")

    fig = panels_by_aspect(
        plt, data, ("mean", "min", "max"),
        lambda c: f"{case_label(c, tex=True)} ($F_b/mg$ = {c['Fb_over_weight_early_mean'].iloc[0]:.2f})",
        "no basal force measured", r"$F_b/W_{D_\mathrm{silo}}$",
        f"campaign {campaign.name}: basal force, mean over repeats (band: min–max)", under=weight_line)
    return _save(fig, data, out, "basal_force", formats)


def packing_vs_aspect(inp: ReportInput) -> list[Path]:
    campaign, df, out, formats = inp.campaign, inp.table, inp.out_dir, inp.formats
    plt = _plt()
    fin = df[df["status"] == "finished"]
    rec = []
    for (ld, dsilo), g in fin.groupby(["L_over_d", "silo_diameter_m"], sort=True):
        m, s, k = _agg(g, "packing_fraction_settled")
        if k:
            rec.append({"L_over_d": ld, "silo_diameter_m": dsilo, "phi_mean": m, "phi_std": s, "n_runs": k})
    data = pd.DataFrame(rec, columns=["L_over_d", "silo_diameter_m", "phi_mean", "phi_std", "n_runs"])
    fig, ax = plt.subplots(figsize=(4.6, 3.4))
    for dsilo, g in data.groupby("silo_diameter_m", sort=True):
        ax.errorbar(g["L_over_d"], g["phi_mean"], yerr=g["phi_std"], marker="o", capsize=2,
                    label=rf"$D_\mathrm{{silo}}$ = {dsilo * 1e3:.3g} mm")
    if len(data):
        ax.legend()
    else:
        no_data(ax, "no settled packing measured")
    ax.set_xlabel("$L/d$")
    ax.set_ylabel(r"settled packing fraction $\phi$")
    ax.set_title(f"campaign {campaign.name}: settled packing vs elongation")
    return _save(fig, data, out, "packing_vs_aspect", formats)

