"""``orifice_curves``: the orifice-region ⟨φ⟩, ⟨v_z⟩ (m/s), ⟨O_zz⟩ (``orifice_region.csv`` of ``silowf fields``)
against m / m_Dsilo per case, mean over repeats with a min–max band (the paper's figure 6)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ...campaign.figures import MASS_LABEL, _plt, _save, band, case_curves, case_label, no_data
from ...rundir import DISCHARGE_CSV, ORIFICE_CSV
from .. import ReportInput

ORIFICE_FIELDS = (("phi", r"$\langle\phi\rangle$"), ("vz_m_per_s", r"$\langle v_z\rangle$ (m s$^{-1}$)"),
                  ("Ozz", r"$\langle O_{zz}\rangle$"))


def orifice_column(column: str):
    """Reader of (m/m_Dsilo, column) from a run's orifice_region.csv; m_Dsilo from its discharge.csv."""
    def read(run_dir: Path):
        d = pd.read_csv(run_dir / DISCHARGE_CSV, usecols=["mass_in_silo_kg", "m_over_mDsilo"]).dropna()
        d = d[d["m_over_mDsilo"] > 0]
        m_Dsilo = float((d["mass_in_silo_kg"] / d["m_over_mDsilo"]).median())
        o = pd.read_csv(run_dir / ORIFICE_CSV, usecols=["mass_in_silo_kg", column]).dropna()
        return o["mass_in_silo_kg"].to_numpy(float) / m_Dsilo, o[column].to_numpy(float)
    return read


def orifice_curves(inp: ReportInput) -> list[Path]:
    campaign, store, df, out, formats = inp.campaign, inp.store, inp.table, inp.out_dir, inp.formats
    plt = _plt()
    parts = []
    for col, _ in ORIFICE_FIELDS:
        c = case_curves(store, df, orifice_column(col))
        c.insert(0, "field", col)
        parts.append(c)
    # a field no run has (O_zz of spheres) is an empty, untyped frame: left out, the others keep their floats
    data = pd.concat([p for p in parts if len(p)] or parts[:1], ignore_index=True)
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    for ax, (col, name) in zip(axes, ORIFICE_FIELDS):
        sub = data[data["field"] == col]
        for _, c in sub.groupby("case_id", sort=False):
            band(ax, c, "mean", "min", "max", case_label(c, aspect=True, tex=True))
        ax.set_xlabel(MASS_LABEL)
        ax.set_ylabel(name)
        ax.invert_xaxis()
    if len(data):
        axes[0].legend()
    else:
        no_data(axes, "no orifice_region.csv (run silowf fields RUN_DIR)", at=1)
    fig.suptitle(f"campaign {campaign.name}: orifice region (cylinder $D$ × $L/2$), mean over repeats "
                 "(band: min–max)")
    return _save(fig, data, out, "orifice_curves", formats)

