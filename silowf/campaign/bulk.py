"""Campaign figures of the bulk response (beside the flow-rate figures of :mod:`.figures`), each in the formats
asked for (PNG by default; PDF, SVG; drawn under :func:`silowf.styles.style` by the report) with the CSV of
what is plotted:

- ``beverloo``: initial mass flow rate against orifice diameter per (L/d, silo) group with at least three
  orifices, and the Beverloo fit W = C ρ_b √g (D − k d*)^{5/2} (ρ_b = settled φ × grain density) with the
  standard errors of C and k; ``beverloo_fit.csv`` holds the fitted constants (``phi_source``: ``estimate``
  when the runs did not dump grains, so ρ_b uses the scene model's poured-fill estimate instead);
- ``basal_force``: F_b / W_Dsilo against m / m_Dsilo per case (mean over repeats, min–max band) with the
  hydrostatic line F_b = m g, and per case the ratio of the basal force to the weight in the silo early in
  the discharge (the Janssen screening; 1 = no wall support);
- ``packing_vs_aspect``: settled packing fraction against L/d (mean ± sd over the runs of each L/d and silo);
- ``flow_trend``: late / early flow rate per run — the mean flow rate at 0.35 ≤ m/m_Dsilo ≤ 0.55 (before the
  final drop) divided by the mean over the first 0.2 of m/m_Dsilo after the opening (see
  :func:`late_over_early`) — against D_silo/D, mean ± sd over the repeats of each case. Averages over
  hundreds of grains, so unlike peak/initial (the maximum of a noisy curve) it is not biased upwards by
  the flow-rate noise; ``regime_trend``: the regime map (the paper's figure 8) from it, each case
  increasing / constant / decreasing / undetermined by its mean and standard error (:data:`TREND_BAND`);
  ``late_over_fixed_*`` / ``regime_fixed`` in the same CSV: the same with the early band fixed at
  0.8 ≤ m/m_Dsilo ≤ 1.0 (further from the opening transient; needs a fill above one silo diameter), and
  likewise ``_mid`` (0.55–0.75) and ``_upper`` (1.4–1.8; a fill of two silo diameters), see
  :data:`TREND_BANDS`;
  ``flow_bands.csv``: each case's mean flow rate in fixed bands of m/m_Dsilo (:data:`FLOW_BANDS`), to
  compare a tall fill's steady rate with a short fill's late rate in the same silo;
- ``trend.csv`` (+ ``trend_runs.csv``, one row per run): **the primary trend test** (:mod:`.trend`: :func:`trend_bands`,
  :func:`trend_verdict`): per run, the ratio of the mean flow rates in a late and an early band of m/m_Dsilo
  placed inside the run's steady interval, between its opening transient and the onset of its final
  transient (found per run by a two-segment fit); per case, engine and contact model the mean over the
  seeds with a Student-t 95 % interval, and the verdict increasing / decreasing / constant / undetermined
  by where that interval lies against 1 ± :data:`TREND_BAND`. The late/early, late/fixed, … ratios of
  ``flow_trend`` are secondary;
- ``stagnant_zone``: the stagnant fraction of the bed — the part of the granular volume (φ > 0.3, weighted
  by 2πr on the (r, z) grid) where |v| < 0.05 √(g D) — at the snapshots of ``silowf fields`` (80/60/40/20 %
  of the bed height), mean ± sd over the repeats of each case (the paper's figure 7, in one number);
- ``orifice_curves``: the orifice-region ⟨φ⟩, ⟨v_z⟩, ⟨O_zz⟩ (``orifice_region.csv`` of ``silowf fields``)
  against m / m_Dsilo per case, mean over repeats with a min–max band (the paper's figure 6).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from .. import atomic
from ..errors import InputError
from ..resolved import ResolvedRecord, load_resolved
from ..rundir import DISCHARGE_CSV, FIELDS_H5, ORIFICE_CSV, RESOLVED_NAME
from .figures import (CASE_COLUMNS, MASS_LABEL, _agg, _ld, _plt, _save, band, case_curves, case_keys, case_label,
                      discharge_column, panels_by_aspect, plot_regimes)
from .spec import Campaign
from .store import Store
from .trend import EARLY_OFFSET, EARLY_WIDTH, LATE_WINDOW, TREND_BAND, finite_values, ratio_or_nan, flow_vs_mass, trend

#: the part of the discharge used for the basal-force / weight ratio: m/m_0 from 0.9 down to 0.6 (after the
#: opening transient, before the heap empties)
EARLY_DISCHARGE = (0.6, 0.9)


def _resolved(store: Store, run_id: str) -> ResolvedRecord | None:
    try:
        return load_resolved(store.run_dir(run_id) / RESOLVED_NAME)
    except InputError:
        return None


def _run_rows(store: Store, df: pd.DataFrame) -> pd.DataFrame:
    """Finished runs with mass flow rate (kg/s), grain d* (m), grain density, gravity from the resolved scene."""
    rec = []
    for _, r in df[df["status"] == "finished"].iterrows():
        res = _resolved(store, r["run_id"])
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


def beverloo(campaign: Campaign, store: Store, df: pd.DataFrame, out: Path, formats=("png",)) -> list[Path]:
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
        measured = np.isfinite(g["phi_settled"]).all()
        phi = g["phi_settled"] if measured else g["phi_estimate"]
        rho_b = float(phi.mean() * g["density_kg_m3"].iloc[0])
        f = beverloo_fit(pts["orifice_diameter_m"].to_numpy(float), pts["W_mean_kg_per_s"].to_numpy(float),
                         pts["W_std_kg_per_s"].to_numpy(float), rho_b, float(g["g"].iloc[0]),
                         float(g["d_star_m"].iloc[0]))
        fits.append({"L_over_d": ld, "silo_diameter_m": dsilo, "n_orifices": len(pts), "n_runs": len(g),
                     "rho_b_kg_m3": rho_b, "phi_source": "measured" if measured else "estimate",
                     "d_star_m": float(g["d_star_m"].iloc[0]), **f})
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
        axes[0].text(0.5, 0.5, "fewer than 3 orifices per group", ha="center", va="center",
                     transform=axes[0].transAxes)
        for ax in axes:  # one message, no empty frames
            ax.set_axis_off()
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


def basal_force(campaign: Campaign, store: Store, df: pd.DataFrame, out: Path, formats=("png",)) -> list[Path]:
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


def packing_vs_aspect(campaign: Campaign, df: pd.DataFrame, out: Path, formats=("png",)) -> list[Path]:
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
        ax.text(0.5, 0.5, "no settled packing measured", ha="center", va="center", transform=ax.transAxes)
        ax.set_axis_off()
    ax.set_xlabel("$L/d$")
    ax.set_ylabel(r"settled packing fraction $\phi$")
    ax.set_title(f"campaign {campaign.name}: settled packing vs elongation")
    return _save(fig, data, out, "packing_vs_aspect", formats)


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


def flow_trend(campaign: Campaign, store: Store, df: pd.DataFrame, out: Path, formats=("png",)) -> list[Path]:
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
        ax.text(0.5, 0.5, "no run covers both bands", ha="center", va="center", transform=ax.transAxes)
        ax.set_axis_off()
    ax.set_xlabel(r"$D_\mathrm{silo}/D$")
    ax.set_ylabel(r"$W_\mathrm{late}/W_\mathrm{early}$")
    ax.set_title(f"campaign {campaign.name}: flow-rate trend (mean ± sd over repeats)")
    files = _save(fig, data, out, "flow_trend", formats)
    title = f"campaign {campaign.name}: regime from late/early (± {TREND_BAND:.0%}, 2 standard errors)"
    return files + _save(plot_regimes(data, title), data, out, "regime_trend", formats) + [flow_bands(store, df, out)]


#: stagnant: |v| below this fraction of the orifice velocity scale √(g D); bed: φ above STAGNANT_PHI_MIN
STAGNANT_VELOCITY = 0.05
STAGNANT_PHI_MIN = 0.3


def stagnant_fractions(fields_h5: Path, orifice_diameter_m: float, g: float = 9.81) -> dict[str, float]:
    """Stagnant fraction of the bed per (r, z) snapshot of a ``silowf fields`` file (see the module doc)."""
    import h5py

    v_stag = STAGNANT_VELOCITY * math.sqrt(g * orifice_diameter_m)
    out = {}
    with h5py.File(fields_h5, "r") as f:
        for name, snap in f["snapshots"].items():
            r = snap["grid/r"][()]
            phi = snap["packing_fraction"][()]
            speed = np.linalg.norm(snap["velocity"][()], axis=-1)
            weight = np.broadcast_to(2 * np.pi * r[None, :], phi.shape)
            bed = (phi > STAGNANT_PHI_MIN) & np.isfinite(speed)
            total = float((weight * bed).sum())
            out[name] = float((weight * (bed & (speed < v_stag))).sum() / total) if total > 0 else math.nan
    return out


def stagnant_zone(campaign: Campaign, store: Store, df: pd.DataFrame, out: Path, formats=("png",)) -> list[Path]:
    plt = _plt()
    fin = df[df["status"] == "finished"]
    rec = []
    for case_id, g in fin.groupby("case_id", sort=False):
        per_run = []
        for _, row in g.iterrows():
            path = store.run_dir(row["run_id"]) / FIELDS_H5
            if path.is_file():
                res = _resolved(store, row["run_id"])
                per_run.append(stagnant_fractions(path, float(row["orifice_diameter_m"]),
                                                  res.gravity_m_per_s2 if res else 9.81))
        if not per_run:
            continue
        for snap in sorted(set().union(*per_run), reverse=True):
            v = np.array([p[snap] for p in per_run if snap in p and np.isfinite(p[snap])])
            rec.append({**case_keys(case_id, g), "snapshot": snap, "n_runs": len(v),
                        "stagnant_mean": v.mean() if v.size else math.nan,
                        "stagnant_std": v.std(ddof=1) if v.size > 1 else math.nan})
    data = pd.DataFrame(rec, columns=CASE_COLUMNS + ["snapshot", "n_runs", "stagnant_mean", "stagnant_std"])
    fig, ax = plt.subplots(figsize=(5.2, 3.6))
    for _, c in data.groupby("case_id", sort=False):
        ax.errorbar(range(len(c)), c["stagnant_mean"], yerr=c["stagnant_std"].fillna(0), marker="o", capsize=2,
                    label=case_label(c, aspect=True, tex=True))
        ax.set_xticks(range(len(c)), [s.replace("bed_", "").replace("pct", " %") for s in c["snapshot"]])
    if len(data):
        ax.legend()
    else:
        ax.text(0.5, 0.5, "no fields.h5 (run silowf fields RUN_DIR)", ha="center", va="center", transform=ax.transAxes)
        ax.set_axis_off()
    ax.set_xlabel("snapshot (bed height)")
    ax.set_ylabel(rf"stagnant fraction ($|v| < {STAGNANT_VELOCITY:g}\sqrt{{gD}}$)")
    ax.set_title(f"campaign {campaign.name}: stagnant zone (mean ± sd over repeats)")
    return _save(fig, data, out, "stagnant_zone", formats)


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


def orifice_curves(campaign: Campaign, store: Store, df: pd.DataFrame, out: Path, formats=("png",)) -> list[Path]:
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
        axes[1].text(0.5, 0.5, "no orifice_region.csv (run silowf fields RUN_DIR)", ha="center", va="center",
                     transform=axes[1].transAxes)
        for ax in axes:
            ax.set_axis_off()
    fig.suptitle(f"campaign {campaign.name}: orifice region (cylinder $D$ × $L/2$), mean over repeats "
                 "(band: min–max)")
    return _save(fig, data, out, "orifice_curves", formats)


def make_all(campaign: Campaign, store: Store, df: pd.DataFrame, out: Path, formats=("png",)) -> list[Path]:
    """The figures above (and the trend tables) in ``formats``."""
    return beverloo(campaign, store, df, out, formats) + basal_force(campaign, store, df, out, formats) + \
        packing_vs_aspect(campaign, df, out, formats) + flow_trend(campaign, store, df, out, formats) + \
        trend(store, df, out) + stagnant_zone(campaign, store, df, out, formats) + \
        orifice_curves(campaign, store, df, out, formats)
