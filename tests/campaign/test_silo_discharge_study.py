"""The silo-discharge study (silowf.studies.silo_discharge): its fits, secondary ratios and stagnant-zone
measures on inputs whose answer is known, and how a campaign names its study."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from silowf.campaign import load_campaign, write_report
from silowf.studies.silo_discharge.stagnant import (CORE_FRACTION, STAGNANT_COLUMNS, STAGNANT_VELOCITY,
                                                    snapshot_measures, stagnant_measures)

from camphelp import fill_runs, run_cli


def test_beverloo_fit_recovers_known_constants():
    from silowf.studies.silo_discharge.beverloo import beverloo_fit

    C, k, rho_b, g, d = 0.58, 1.4, 0.6 * 2500, 9.81, 2e-3
    D = np.array([4.0, 5.0, 6.5, 8.0]) * d
    W = C * rho_b * np.sqrt(g) * (D - k * d) ** 2.5
    f = beverloo_fit(D, W, np.zeros_like(W), rho_b, g, d)
    assert f["C"] == pytest.approx(C, rel=1e-9) and f["k"] == pytest.approx(k, rel=1e-9)
    assert f["C_err"] < 1e-6 and f["k_err"] < 1e-6
    # 2 % scatter: the constants move, and the uncertainties grow to cover them
    Wn = W * np.array([1.02, 0.98, 1.01, 0.99])
    fn = beverloo_fit(D, Wn, 0.02 * Wn, rho_b, g, d)
    assert abs(fn["C"] - C) < 3 * fn["C_err"] and abs(fn["k"] - k) < 3 * fn["k_err"]
    assert fn["k_err"] > 0.01


def test_late_over_early_cuts_the_early_band_of_a_low_fill(tmp_path):
    """Flow rate q = 1 + m (linear in m/m_Dsilo): late band [0.35, 0.55] has mean 1.45; a fill topping at
    0.8 gets the early band [0.55, 0.75] (cut where the late band begins, mean 1.65); one topping at 0.6
    keeps less than half of the early band: NaN."""
    from silowf.campaign.trend import flow_vs_mass
    from silowf.studies.silo_discharge.bands import late_over_early

    for top, expect in ((1.2, None), (0.8, 1.45 / 1.65), (0.6, math.nan)):
        m = np.linspace(top, 0.0, 2001)
        pd.DataFrame({"m_over_mDsilo": m, "flow_rate_grains_per_s": 1.0 + m, "edge_affected": 0}).to_csv(
            tmp_path / "discharge.csv", index=False)
        got = late_over_early(*flow_vs_mass(tmp_path))
        if top == 1.2:
            expect = 1.45 / (1.0 + 0.5 * (top - 0.05 + top - 0.25))  # full early band [0.95, 1.15]
        assert (math.isnan(got) and math.isnan(expect)) or got == pytest.approx(expect, rel=1e-3)


def test_trend_regime_needs_the_mean_two_standard_errors_and_the_band_away_from_one():
    from silowf.campaign.trend import TREND_BAND
    from silowf.studies.silo_discharge.bands import trend_regime

    assert TREND_BAND == 0.10
    se, reg = trend_regime([1.0, 1.2])
    assert se == pytest.approx(0.1) and reg == "undetermined"  # 1.1 ± 0.2: neither
    assert trend_regime([1.12, 1.10, 1.15, 1.09])[1] == "increasing"  # 1.115 ± 0.027
    assert trend_regime([1.06, 1.07, 1.05, 1.06])[1] == "constant"  # significant, but inside the band
    assert trend_regime([0.97, 1.0, 0.99, 1.01])[1] == "constant"
    assert trend_regime([0.80, 0.82, 0.79])[1] == "decreasing"
    assert trend_regime([1.5, 0.9])[1] == "undetermined"  # large, but within its spread
    assert trend_regime([1.3])[1] == "undetermined"  # one repeat has no spread


def test_stagnant_fraction_of_a_known_field(tmp_path):
    """(r, z) snapshot with a moving core r < R/2 and a still annulus: the stagnant fraction is the annulus
    volume share 1 - (1/2)^2 = 0.75 (cell-centred r, weighted by 2πr); empty cells (φ = 0) do not count."""
    import h5py

    nr, nz, R = 40, 10, 0.02
    r = (np.arange(nr) + 0.5) * R / nr
    z = np.linspace(0, 0.05, nz)
    phi = np.full((nz, nr), 0.6)
    phi[-2:] = 0.0  # free space above the bed
    vel = np.zeros((nz, nr, 3))
    vel[:, r < R / 2, 2] = -0.5
    with h5py.File(tmp_path / "fields.h5", "w") as f:
        g = f.create_group("snapshots/bed_80pct")
        g["grid/r"], g["grid/z"], g["packing_fraction"], g["velocity"] = r, z, phi, vel
    frac = stagnant_measures(tmp_path / "fields.h5", orifice_diameter_m=0.01)
    assert frac["bed_80pct"].stagnant == pytest.approx(0.75, abs=1e-12)
    # the core r < R/2 is wider than the orifice's channel (r < D/2 = R/4): the outside share is the annulus'
    # share of the bed at r > D/2, (1 - 1/4) / (1 - 1/16) = 0.8; the core measure finds the moving core
    assert frac["bed_80pct"].stagnant_outside_channel == pytest.approx(0.8, abs=1e-12)
    assert frac["bed_80pct"].outside_core == pytest.approx(0.75, abs=1e-12)




def _plug(nr: int, nz: int, R: float, R_c: float, u: float = 0.5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cell-centred (r, φ, v) of a uniform bed (φ = 0.6) in plug flow, v_z = −u at r < R_c, still outside."""
    r = (np.arange(nr) + 0.5) * R / nr
    vel = np.zeros((nz, nr, 3))
    vel[:, r < R_c, 2] = -u
    return r, np.full((nz, nr), 0.6), vel


def test_plug_flow_inside_a_core_gives_the_known_shares():
    """Plug flow at r < R_c = 0.375 R (a cell edge; the midpoint rule of ∫ 2πr dr is exact), D = R/2: the bed
    outside the core is 1 − R_c²/R² = 0.859375, stagnant as well; outside the orifice's channel (r > D/2) the
    still share is (R² − R_c²) / (R² − D²/4) = 0.91666…"""
    R, D = 0.02, 0.01
    R_c = 0.375 * R
    m = snapshot_measures(*_plug(40, 12, R, R_c), orifice_diameter_m=D)
    assert m.stagnant == pytest.approx(1 - (R_c / R) ** 2, abs=1e-12)
    assert m.outside_core == pytest.approx(1 - (R_c / R) ** 2, abs=1e-12)
    assert m.stagnant_outside_channel == pytest.approx((R ** 2 - R_c ** 2) / (R ** 2 - D ** 2 / 4), abs=1e-12)


@pytest.mark.parametrize("dsilo_over_D,nr", [(2.0, 40), (2.8, 56)])
def test_only_the_orifice_channel_flowing_reads_one_outside_it_in_any_silo(dsilo_over_D, nr):
    """The narrow and the wide silo with only the channel r < D/2 flowing: the raw share differs by geometry
    alone (1 − (D/D_silo)²: 0.75 and 0.872), the share outside the channel is 1 in both."""
    D = 0.01
    m = snapshot_measures(*_plug(nr, 8, dsilo_over_D * D / 2, D / 2), orifice_diameter_m=D)
    assert m.stagnant == pytest.approx(1 - dsilo_over_D ** -2, abs=1e-12)
    assert m.outside_core == pytest.approx(1 - dsilo_over_D ** -2, abs=1e-12)
    assert m.stagnant_outside_channel == pytest.approx(1.0, abs=1e-12)


def test_core_per_height_funnel_mass_flow_and_a_still_axis():
    """Three equal blocks of heights: funnel flow (plug at r < R_c), mass flow (the whole width at one speed,
    no core edge) and a still axis (no core): outside the core (1 − R_c²/R²)/3 + 0 + 1/3."""
    R, D, nr = 0.02, 0.01, 40
    R_c = 0.5 * R
    r, phi, vel = _plug(nr, 12, R, R_c)
    vel[4:8, :, 2] = -0.3
    vel[8:, :, 2] = 0.0
    m = snapshot_measures(r, phi, vel, D)
    expect = (1 - (R_c / R) ** 2) / 3 + 1 / 3
    assert m.outside_core == pytest.approx(expect, abs=1e-12) and m.stagnant == pytest.approx(expect, abs=1e-12)


def test_the_core_ends_at_the_first_slow_cell_from_the_axis():
    """Fast at r < R_c, a slow ring of two cells (below v_s and below CORE_FRACTION of the axis speed), fast
    again beyond: the core ends at the ring, so the fast outer bed is outside the core but not stagnant."""
    R, D, nr, u = 0.02, 0.01, 40, 0.5
    r, phi, vel = _plug(nr, 6, R, 0.3 * R, u)
    v_s = STAGNANT_VELOCITY * math.sqrt(9.81 * D)
    ring = (r > 0.3 * R) & (r < 0.4 * R)
    vel[:, ring, 2] = -0.5 * min(v_s, CORE_FRACTION * u)
    vel[:, r > 0.4 * R, 2] = -0.6 * u
    m = snapshot_measures(r, phi, vel, D)
    assert m.outside_core == pytest.approx(1 - 0.3 ** 2, abs=1e-12)
    assert m.stagnant == pytest.approx(0.4 ** 2 - 0.3 ** 2, abs=1e-12)


def _funnel_field(seed: int = 7):
    """A noisy funnel: φ 0.2–0.7 (some cells not bed), v_z a Gaussian profile widening with height, a few
    empty cells (NaN velocity)."""
    rng = np.random.default_rng(seed)
    nr, nz, R = 48, 30, 0.02
    r = (np.arange(nr) + 0.5) * R / nr
    z = np.linspace(0, 0.04, nz)[:, None]
    sigma = 0.002 + 0.15 * z
    vel = rng.normal(0, 0.004, (nz, nr, 3))
    vel[..., 2] -= 0.4 * np.exp(-r[None, :] ** 2 / (2 * sigma ** 2)) * (1 + 0.2 * rng.standard_normal((nz, nr)))
    phi = rng.uniform(0.2, 0.7, (nz, nr))
    vel[rng.random((nz, nr)) < 0.03] = np.nan
    return r, phi, vel


def test_measures_are_invariant_under_velocity_and_froude_scaling():
    """Velocities × s with g × s² (the threshold √(gD) scales with them), and lengths × λ with velocities × √λ
    (Froude similarity): every share unchanged, on a noisy funnel where they are neither 0 nor 1."""
    r, phi, vel = _funnel_field()
    D, g = 0.012, 9.81
    base = snapshot_measures(r, phi, vel, D, g)
    for name in ("stagnant", "stagnant_outside_channel", "outside_core"):
        assert 0.05 < getattr(base, name) < 0.95, (name, base)
    assert base.outside_core != pytest.approx(base.stagnant, abs=0.01)  # two different measures
    s, lam = 3.7, 4.2
    for m in (snapshot_measures(r, phi, s * vel, D, g * s * s),
              snapshot_measures(lam * r, phi, math.sqrt(lam) * vel, lam * D, g)):
        for name in ("stagnant", "stagnant_outside_channel", "outside_core"):
            assert getattr(m, name) == pytest.approx(getattr(base, name), abs=1e-12), name


def test_no_bed_gives_nan():
    r, phi, vel = _plug(10, 4, 0.02, 0.005)
    m = snapshot_measures(r, np.zeros_like(phi), vel, 0.01)
    assert all(math.isnan(x) for x in (m.stagnant, m.stagnant_outside_channel, m.outside_core))


@pytest.mark.slow
def test_stagnant_zone_csv_keeps_its_columns_and_adds_the_normalised_ones(write_campaign, tmp_path, monkeypatch):
    """A campaign whose two runs carry a plug-flow fields.h5 (plug at r < 0.75 R_silo): stagnant_zone.csv has
    the old columns first, in order, then the two normalised measures, with the known values."""
    import h5py

    monkeypatch.setenv("FAKE_RUN_SLEEP", "0.01")
    p = write_campaign("""
        base: scenes/tiny.yaml
        set: {silo.diameter: 14 d*}
        repeats: 2
    """)
    c = load_campaign(p)
    out = tmp_path / "out"
    fill_runs(c, out)
    from silowf.campaign import summary
    from silowf.campaign.store import Store
    _, _, summ = summary.write(c, Store(out))
    R, D = summ["silo_diameter_m"].iloc[0] / 2, summ["orifice_diameter_m"].iloc[0]
    r, phi, vel = _plug(40, 10, R, 0.75 * R)
    for rid in summ["run_id"]:
        with h5py.File(out / "runs" / rid / "fields.h5", "w") as f:
            for snap in ("bed_80pct", "bed_40pct"):
                g = f.create_group(f"snapshots/{snap}")
                g["grid/r"], g["grid/z"], g["packing_fraction"], g["velocity"] = r, np.arange(10.0), phi, vel
    write_report(c, out)
    t = pd.read_csv(out / "figures" / "stagnant_zone.csv")
    old = ["case_id", "sweep", "label", "L_over_d", "silo_diameter_m", "D_over_d_star", "Dsilo_over_D", "snapshot",
           "n_runs", "stagnant_mean", "stagnant_std"]
    assert list(t.columns) == STAGNANT_COLUMNS and STAGNANT_COLUMNS[:len(old)] == old
    assert list(t["snapshot"]) == ["bed_80pct", "bed_40pct"] and (t["n_runs"] == 2).all()
    outside = r > D / 2
    assert t["stagnant_mean"].to_numpy() == pytest.approx(1 - 0.75 ** 2, rel=1e-7)  # CSV: 8 digits
    assert t["outside_core_mean"].to_numpy() == pytest.approx(1 - 0.75 ** 2, rel=1e-7)
    assert t["stagnant_outside_channel_mean"].to_numpy() == pytest.approx(
        r[outside & (r > 0.75 * R)].sum() / r[outside].sum(), rel=1e-7)
    assert t["stagnant_std"].to_numpy() == pytest.approx(0.0, abs=1e-12)


@pytest.mark.slow
def test_a_campaign_names_its_study(write_campaign, tmp_path):
    """``study:`` absent or naming the default gives the same report files; an unknown one is refused at load,
    exit 2, one message naming the key and the known studies, nothing written."""
    from silowf.campaign.store import Store
    from silowf.errors import InputError
    from silowf.studies.registry import DEFAULT_STUDY

    names = []
    for i, extra in enumerate(("", f"study: {DEFAULT_STUDY}\n")):
        c = load_campaign(write_campaign("base: scenes/tiny.yaml\n" + extra, name=f"c{i}.yaml"))
        out = tmp_path / f"out{i}"
        Store(out).write_plan(c, {})
        names.append(sorted(f.name for f in write_report(c, out)))
    assert names[0] == names[1] and "stagnant_zone.csv" in names[0] and "trend.csv" in names[0]
    bad = write_campaign("base: scenes/tiny.yaml\nstudy: silo-dischrge\n", name="bad.yaml")
    with pytest.raises(InputError, match="study.*silo-dischrge.*known: silo-discharge"):
        load_campaign(bad)
    r = run_cli(["campaign", "report", bad, "-o", tmp_path / "bad-out"])
    assert r.returncode == 2 and r.stderr.count("error") == 1 and "study" in r.stderr, r.stderr
    assert not (tmp_path / "bad-out").exists()
