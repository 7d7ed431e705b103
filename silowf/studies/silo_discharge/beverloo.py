"""``beverloo``: initial mass flow rate against orifice diameter per (L/d, silo) group with at least three
orifices, and the Beverloo fit W = C ρ_b √g (D − k d*)^{5/2} (ρ_b = settled φ × grain density, kg/m³) with the
standard errors of C and k; ``beverloo_fit.csv`` holds the fitted constants (``phi_source``: ``estimate``
when the runs did not dump grains, so ρ_b uses the scene model's poured-fill estimate instead)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from ... import atomic
from ...campaign.figures import _ld, _plt, _save, no_data
from ...campaign.store import Store
from .. import ReportInput
from .runs import resolved


def _run_rows(store: Store, df: pd.DataFrame) -> pd.DataFrame:
    """Finished runs with mass flow rate (kg/s), grain d* (m), grain density, gravity from the resolved scene."""
    rec = []
    for _, r in df[df["status"] == "finished"].iterrows():
        res = resolved(store, r["run_id"])
        if res is None:
            continue
        g = res.grains
        rec.append({"run_id": r["run_id"], "case_id": r["case_id"], "label": r["label"],
                    "L_over_d": r["L_over_d"], "silo_diameter_m": r["silo_diameter_m"],
                    "orifice_diameter_m": r["orifice_diameter_m"], "D_over_d_star": r["D_over_d_star"],
                    "d_star_m": g.d_star_m, "density_kg_m3": g.density_kg_m3, "g": res.gravity_m_per_s2,
                    "W_kg_per_s": float(r["initial_flow_rate_grains_per_s"]) * g.mass_kg,
                    "phi_settled": float(r["packing_fraction_settled"]),
                    "phi_estimate": float(g.packing_fraction_estimate)})
    return pd.DataFrame(rec)


def beverloo_fit(D: np.ndarray, W: np.ndarray, W_err: np.ndarray, rho_b: float, g: float, d_star: float) -> dict:
    """Fit W = C ρ_b √g (D − k d*)^{5/2} through its linear form W^{2/5} = a D + b (weighted by the
    propagated errors of W^{2/5}; the covariance is scaled by the reduced χ², so scatter beyond the
    error bars widens the uncertainties). Returns C, k and their standard errors."""
    y = W ** 0.4
    sy = 0.4 * W ** -0.6 * W_err
    pos = sy[sy > 0]
    sy = np.where(sy > 0, sy, pos.mean() if pos.size else 0.05 * y.mean())
    (a, b), cov = np.polyfit(D, y, 1, w=1.0 / sy, cov=True)
    C = a ** 2.5 / (rho_b * math.sqrt(g))
    k = -b / (a * d_star)
    # error propagation: C ∝ a^{5/2}; k = -b / (a d*)
    sC = 2.5 * C * math.sqrt(cov[0, 0]) / a
    J = np.array([b / (a * a * d_star), -1.0 / (a * d_star)])
    sk = float(math.sqrt(J @ cov @ J))
    return {"C": float(C), "C_err": float(sC), "k": float(k), "k_err": sk, "slope": float(a), "intercept": float(b)}


def beverloo(inp: ReportInput) -> list[Path]:
    campaign, store, df, out, formats = inp.campaign, inp.store, inp.table, inp.out_dir, inp.formats
    plt = _plt()
    runs = _run_rows(store, df)
    points, fits = [], []
    if len(runs):
        runs = runs[np.isfinite(runs["W_kg_per_s"])]
    groups = list(runs.groupby(["L_over_d", "silo_diameter_m"], sort=True)) if len(runs) else []
    for (ld, dsilo), g in groups:
        cases = g.groupby("orifice_diameter_m", sort=True)
        if cases.ngroups < 3:
            continue
        for D, c in cases:
            points.append({"L_over_d": ld, "silo_diameter_m": dsilo, "orifice_diameter_m": D,
                           "D_over_d_star": c["D_over_d_star"].iloc[0], "n_runs": len(c),
                           "W_mean_kg_per_s": c["W_kg_per_s"].mean(),
                           "W_std_kg_per_s": c["W_kg_per_s"].std(ddof=1) if len(c) > 1 else 0.0})
        pts = pd.DataFrame([p for p in points if p["L_over_d"] == ld and p["silo_diameter_m"] == dsilo])
        measured = np.isfinite(g.phi_settled).all()
        phi = g.phi_settled if measured else g.phi_estimate
        rho_b = float(phi.mean() * g.density_kg_m3.iloc[0])
        f = beverloo_fit(pts["orifice_diameter_m"].to_numpy(float), pts["W_mean_kg_per_s"].to_numpy(float),
                         pts["W_std_kg_per_s"].to_numpy(float), rho_b, float(g.g.iloc[0]),
                         float(g.d_star_m.iloc[0]))
        fits.append({"L_over_d": ld, "silo_diameter_m": dsilo, "n_orifices": len(pts), "n_runs": len(g),
                     "rho_b_kg_m3": rho_b, "phi_source": "measured" if measured else "estimate",
                     "d_star_m": float(g.d_star_m.iloc[0]), **f})
    data = pd.DataFrame(points, columns=["L_over_d", "silo_diameter_m", "orifice_diameter_m", "D_over_d_star",
                                         "n_runs", "W_mean_kg_per_s", "W_std_kg_per_s"])
    fig, axes = plt.subplots(1, 2, figsize=(8.4, 3.4))
    for f in fits:
        sub = data[(data["L_over_d"] == f["L_over_d"]) & (data["silo_diameter_m"] == f["silo_diameter_m"])]
        D = sub["orifice_diameter_m"].to_numpy(float)
        lab = (rf"{_ld(f['L_over_d'])}, $D_\mathrm{{silo}}$ = {f['silo_diameter_m'] * 1e3:.3g} mm: $C$ = "
               rf"{f['C']:.2f} ± {f['C_err']:.2f}, $k$ = {f['k']:.2f} ± {f['k_err']:.2f}")
        e = axes[0].errorbar(sub["D_over_d_star"], sub["W_mean_kg_per_s"] * 1e3, yerr=sub["W_std_kg_per_s"] * 1e3,
                             marker="o", ls="none", capsize=2, label=lab)
        Dd = np.linspace(D.min() * 0.9, D.max() * 1.05, 100)
        Wf = np.clip(f["slope"] * Dd + f["intercept"], 0, None) ** 2.5
        axes[0].plot(Dd / f["d_star_m"], Wf * 1e3, color=e[0].get_color(), lw=1)
        axes[1].errorbar(sub["D_over_d_star"], sub["W_mean_kg_per_s"] ** 0.4,
                         yerr=0.4 * sub["W_mean_kg_per_s"] ** -0.6 * sub["W_std_kg_per_s"], marker="o", ls="none",
                         capsize=2, color=e[0].get_color())
        axes[1].plot(Dd / f["d_star_m"], f["slope"] * Dd + f["intercept"], color=e[0].get_color(), lw=1)
    if fits:
        axes[0].legend()
    else:
        no_data(axes, "fewer than 3 orifices per group")  # one message, no empty frames
    axes[0].set_xlabel("$D/d^*$")
    axes[0].set_ylabel(r"initial flow rate $W$ (g s$^{-1}$)")
    axes[1].set_xlabel("$D/d^*$")
    axes[1].set_ylabel(r"$W^{2/5}$ ((kg s$^{-1}$)$^{2/5}$)")
    fig.suptitle(rf"campaign {campaign.name}: Beverloo fit $W = C \rho_b \sqrt{{g}}\,(D - k d^*)^{{5/2}}$ "
                 "(mean ± sd over repeats)")
    files = _save(fig, data, out, "beverloo", formats)
    fit_csv = out / "beverloo_fit.csv"
    with atomic.atomic_path(fit_csv) as tmp:
        pd.DataFrame(fits, columns=["L_over_d", "silo_diameter_m", "n_orifices", "n_runs", "rho_b_kg_m3", "phi_source",
                                    "d_star_m",
                                    "C", "C_err", "k", "k_err", "slope", "intercept"]).to_csv(
            tmp, index=False, float_format="%.8g")
    return files + [fit_csv]

