"""Discharge analysis on synthetic series with known answers (paper sections 2 and 4.1)."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from silowf import discharge as D

G = 1e-5  # grain mass, kg
MD = 1.0  # m_Dsilo, kg
WD = 9.8  # W_Dsilo, N


def series_from_rate(rate_of_x, total=6.0, dt=1e-3, t_open=0.0, delay=0.05, fb=None,
                     n_mass=400_001):
    """Time series of a discharge whose rate (grains/s) is a given function of m/m_Dsilo.

    Time is a function of the discharged mass, t(M) = t0 + int dM / (rate G); it is computed on
    a fine mass grid (midpoint rule, exact for piecewise constant rates up to the grid step) and
    inverted by interpolation.  Starts at t_open, first arrival at t_open + delay, and continues
    0.5 s after the silo is empty."""
    Mg = np.linspace(0.0, total, n_mass)
    mid = 0.5 * (Mg[1:] + Mg[:-1])
    rate = np.vectorize(rate_of_x, otypes=[float])((total - mid) / MD)
    tg = t_open + delay + np.concatenate([[0.0], np.cumsum(np.diff(Mg) / (rate * G))])
    t = np.arange(t_open, tg[-1] + 0.5, dt)
    M = np.interp(t, tg, Mg, left=0.0, right=total)
    fbv = np.full_like(t, 2.0) if fb is None else fb(t, M)
    return {"time_s": t, "discharged_mass_kg": M, "basal_force_N": fbv}


# ---------------------------------------------------------------- smoothing primitives
def test_weights_are_triangular():
    np.testing.assert_allclose(D.bartlett_weights(3), [0.25, 0.5, 0.75, 1, 0.75, 0.5, 0.25])


@pytest.mark.parametrize("edge", ["normalised", "reflect"])
def test_smoothing_preserves_constant_everywhere(edge):
    y = np.full(500, 3.7)
    np.testing.assert_allclose(D.bartlett_smooth(y, 40, edge=edge), 3.7, rtol=1e-14)


def test_smoothing_preserves_line_away_from_ends_and_reflect_up_to_ends():
    x = np.arange(400.0)
    y = 2.0 + 0.5 * x
    s = D.bartlett_smooth(y, 25)
    np.testing.assert_allclose(s[25:-25], y[25:-25], rtol=1e-13)
    assert abs(s[0] - y[0]) > 1.0  # normalised ends are biased on a line...
    np.testing.assert_allclose(D.bartlett_smooth(y, 25, edge="reflect"), y, rtol=1e-13)


def test_smoothing_reduces_white_noise_by_the_expected_factor():
    rng = np.random.default_rng(0)
    y = rng.normal(size=200_000)
    h = 20
    w = D.bartlett_weights(h)
    expected = math.sqrt(np.sum(w**2)) / np.sum(w)
    assert np.std(D.bartlett_smooth(y, h)[h:-h]) == pytest.approx(expected, rel=0.02)


def test_constant_rate_recovered_exactly_up_to_the_ends():
    t = np.arange(0, 5, 1e-3)
    for h in (3, 17, 200):
        _, q = D.flow_rate(t, 0.3 + 2.5 * t, h)
        np.testing.assert_allclose(q, 2.5, rtol=1e-10)


def test_derivative_of_known_curves():
    t = np.arange(0, 20, 2e-3)
    # quadratic mass: smoothing adds a constant, the derivative is exact away from the ends
    a, b = 2.0, 0.3
    h = 50
    _, q = D.flow_rate(t, a * t + 0.5 * b * t * t, h)
    e = 2 * h + 1
    np.testing.assert_allclose(q[e:-e], a + b * t[e:-e], rtol=1e-10)
    # edge error bounded by |b| W / 4 (documented)
    W = 2 * (h + 1) * 2e-3
    assert np.max(np.abs(q - (a + b * t))) < abs(b) * W / 4
    # slow sinusoid: attenuation of the two Bartlett passes is small and known
    w = 2 * np.pi / 5.0
    _, q = D.flow_rate(t, 10 + np.sin(w * t) + 3 * t, h)
    true = w * np.cos(w * t) + 3
    assert np.max(np.abs(q[e:-e] - true[e:-e])) < 0.02 * w


# ---------------------------------------------------------------- analyse: known answers
def test_constant_rate_paper_band():
    Q = 2000.0
    ts = series_from_rate(lambda x: Q, total=6.0)
    r = D.analyse(ts, G, MD, WD, total_mass=6.0, t_open=0.0)
    assert list(r.table.columns[:7]) == list(D.DISCHARGE_COLUMNS)
    assert r.initial_flow_rate_grains_per_s == pytest.approx(Q, rel=1e-6)
    assert r.peak_flow_rate_grains_per_s == pytest.approx(Q, rel=1e-6)
    assert r.ratio == pytest.approx(1.0, abs=1e-6)
    assert r.classification == "constant"
    assert r.initial_window["method"].startswith("paper")
    # duration = 6 kg / (Q G) = 300 s; default window = 5 %
    assert r.discharge_duration_s == pytest.approx(300.0, rel=1e-3)
    assert r.window_s == pytest.approx(15.0, rel=1e-3)
    st = r.table[r.table["steady"] == 1]
    np.testing.assert_allclose(st["flow_rate_grains_per_s"], Q, rtol=1e-6)
    # band samples are those with 5 > m/m_Dsilo > 4
    band = r.table[(r.table.time_s >= r.initial_window["t0_s"]) &
                   (r.table.time_s <= r.initial_window["t1_s"])]
    assert band.m_over_mDsilo.max() < 5 and band.m_over_mDsilo.min() > 4
    np.testing.assert_allclose(r.table["Fb_over_WDsilo"], 2.0 / WD, rtol=1e-12)
    np.testing.assert_allclose(r.table["mass_in_silo_kg"] + r.table["discharged_mass_kg"], 6.0)


def test_linear_increase_is_classified_increasing():
    # rate rises linearly as the silo empties: 1000 at m = 6 m_D to 1600 at m = 0
    rate = lambda x: 1000.0 + 100.0 * (6.0 - x)  # noqa: E731
    ts = series_from_rate(rate, total=6.0)
    r = D.analyse(ts, G, MD, WD, total_mass=6.0, window_s=2.0)
    # initial: mean over the 5..4 band of 1000 + 100 (6 - x) = 1150 (time-weighted mean is
    # slightly below: the rate grows through the band)
    assert 1140 < r.initial_flow_rate_grains_per_s < 1150
    # peak: just before the final transient, close to 1600 but not above
    assert 1560 < r.peak_flow_rate_grains_per_s <= 1600
    assert r.ratio == pytest.approx(r.peak_flow_rate_grains_per_s / r.initial_flow_rate_grains_per_s)
    assert r.classification == "increasing"
    assert r.peak_m_over_mDsilo < 0.5


@pytest.mark.parametrize("jump, expected", [(1.3, "increasing"), (1.05, "constant")])
def test_step_in_rate(jump, expected):
    Q = 1500.0
    ts = series_from_rate(lambda x: Q * (jump if x < 1.5 else 1.0), total=6.0)
    r = D.analyse(ts, G, MD, WD, total_mass=6.0, window_s=3.0)
    assert r.initial_flow_rate_grains_per_s == pytest.approx(Q, rel=1e-6)
    assert r.peak_flow_rate_grains_per_s == pytest.approx(Q * jump, rel=1e-4)
    assert r.ratio == pytest.approx(jump, rel=1e-4)
    assert r.classification == expected


def test_final_transient_is_excluded_from_the_peak():
    # a spike during the final 2 % of the discharge (the final avalanche) must not be the peak
    Q = 1000.0
    ts = series_from_rate(lambda x: Q * (3.0 if x < 0.05 else 1.0), total=6.0)
    r = D.analyse(ts, G, MD, WD, total_mass=6.0)
    assert r.peak_flow_rate_grains_per_s == pytest.approx(Q, rel=1e-3)
    assert r.classification == "constant"
    assert r.steady_interval_s[1] <= r.t_end_s - r.transient_s + 1e-9


def test_poisson_noise_constant_rate():
    rng = np.random.default_rng(4)
    Q, dt, T = 5000.0, 1e-3, 100.0
    t = np.arange(0, T, dt)
    n = np.cumsum(rng.poisson(Q * dt, size=t.size))
    ts = {"time_s": t, "discharged_mass_kg": n * G,
          "basal_force_N": 2.0 + rng.normal(0, 0.2, t.size)}
    total = float(n[-1] * G) + 0.01
    r = D.analyse(ts, G, MD, WD, total_mass=total)
    assert r.initial_flow_rate_grains_per_s == pytest.approx(Q, rel=0.03)
    assert r.ratio < 1.1 and r.classification == "constant"
    assert r.classification_reliable
    assert np.std(r.table["basal_force_N"][r.table.steady == 1]) < 0.02


def test_short_fill_uses_documented_time_window():
    Q = 1000.0
    ts = series_from_rate(lambda x: Q, total=2.0)
    r = D.analyse(ts, G, MD, WD, total_mass=2.0)
    assert r.initial_window["method"].startswith("time window")
    a = r.steady_interval_s[0]
    assert r.initial_window["t0_s"] == pytest.approx(a, abs=2e-3)
    assert r.initial_window["t1_s"] <= a + max(r.window_s, 0.1 * r.discharge_duration_s) + 1e-9
    assert r.initial_flow_rate_grains_per_s == pytest.approx(Q, rel=1e-6)


def test_window_parameter_is_recorded():
    Q = 1000.0
    ts = series_from_rate(lambda x: Q, total=3.0)
    r = D.analyse(ts, G, MD, WD, total_mass=3.0, window_s=1.0)
    assert r.window_s == pytest.approx(1.0, rel=1e-9) and r.window_half_samples == 499
    assert r.window_rule == "given"
    r2 = D.analyse(ts, G, MD, WD, total_mass=3.0)
    assert r2.window_s == pytest.approx(0.05 * r2.discharge_duration_s, rel=0.02)
    assert "5" in r2.window_rule or "0.05" in r2.window_rule


def test_tiny_discharge_has_minimum_window_and_is_undetermined_or_flagged():
    t = np.arange(0, 0.05, 1e-3)
    M = np.clip((t - 0.01) * 100 * G, 0, None)
    r = D.analyse({"time_s": t, "discharged_mass_kg": M}, G, MD, WD, total_mass=1.0)
    assert r.window_half_samples >= 3
    assert r.classification in ("undetermined", "constant", "increasing")
    json.dumps(r.scalars(), allow_nan=False)


def test_open_time_and_nonuniform_sampling():
    Q = 800.0
    ts = series_from_rate(lambda x: Q, total=1.0, t_open=2.0, delay=0.1)
    pre = np.arange(0.0, 2.0, 1e-3)
    t = np.concatenate([pre, ts["time_s"]])
    M = np.concatenate([np.zeros_like(pre), ts["discharged_mass_kg"]])
    r = D.analyse({"time_s": t, "discharged_mass_kg": M}, G, MD, WD, total_mass=1.0, t_open=2.0)
    assert r.table.time_s.iloc[0] >= 2.0 - 1e-9
    assert r.table.t_since_open_s.iloc[0] == pytest.approx(0.0, abs=1e-9)
    assert r.t_first_s == pytest.approx(2.1, abs=2e-3)
    # drop every third sample: resampled, same answer
    keep = np.ones(t.size, bool)
    keep[::3] = False
    r2 = D.analyse({"time_s": t[keep], "discharged_mass_kg": M[keep]}, G, MD, WD,
                   total_mass=1.0, t_open=2.0)
    assert any("resampled" in n for n in r2.notes)
    assert r2.initial_flow_rate_grains_per_s == pytest.approx(Q, rel=1e-3)


def test_missing_total_mass_assumes_empty_silo():
    ts = series_from_rate(lambda x: 1000.0, total=1.0)
    r = D.analyse(ts, G, MD, WD)
    assert r.total_mass_kg == pytest.approx(1.0)
    assert any("total_mass" in n for n in r.notes)
    r2 = D.analyse(ts, G, MD, WD, n_grains=100_000)
    assert r2.total_mass_kg == pytest.approx(1.0)


def test_bad_arguments():
    ts = series_from_rate(lambda x: 1000.0, total=1.0)
    with pytest.raises(ValueError):
        D.analyse(ts, 0.0, MD, WD)
    with pytest.raises(ValueError):
        D.analyse(ts, G, -1.0, WD)
    with pytest.raises(ValueError, match="discharged_mass_kg"):
        D.analyse({"time_s": ts["time_s"]}, G, MD, WD)


def test_scalars_json_safe_and_csv_roundtrip(tmp_path):
    ts = series_from_rate(lambda x: 1200.0, total=1.0, dt=5e-3)
    r = D.analyse(pd.DataFrame(ts), G, MD, WD, total_mass=1.0)
    s = r.scalars()
    json.dumps(s, allow_nan=False)
    assert s["initial_flow_rate_grains_per_s"] == pytest.approx(1200.0, rel=1e-6)
    assert s["flow_rate_classification"] == "constant"
    p = tmp_path / "run" / "discharge.csv"
    D.write_discharge_csv(r, p)
    assert [f.name for f in p.parent.iterdir()] == ["discharge.csv"]
    df = D.read_discharge_csv(p)
    assert list(df.columns[:7]) == list(D.DISCHARGE_COLUMNS)
    np.testing.assert_allclose(df["flow_rate_grains_per_s"], r.table["flow_rate_grains_per_s"],
                               rtol=1e-9)
    # an existing file is replaced whole
    D.write_discharge_csv(r.table.iloc[:10], p)
    assert len(pd.read_csv(p)) == 10
    with pytest.raises(ValueError, match="contract"):
        D.write_discharge_csv(r.table.drop(columns=["basal_force_N"]), p)
    assert len(pd.read_csv(p)) == 10


# ---------------------------------------------------------------- settled packing
def _random_column(n, R, H, d, seed=0):
    rng = np.random.default_rng(seed)
    r = R * np.sqrt(rng.uniform(0, 1, n))
    th = rng.uniform(0, 2 * np.pi, n)
    z = rng.uniform(d / 2, H - d / 2, n)
    return np.column_stack([r * np.cos(th), r * np.sin(th), z])


def test_settled_bed_height_robust_to_outliers():
    d, R, H = 0.002, 0.03, 0.05
    p = _random_column(40_000, R - d / 2, H, d)
    h = D.settled_bed_height(p, d, R)
    assert abs(h - H) < 0.5 * d
    bouncers = np.array([[0.0, 0.0, 2 * H], [0.01, 0.0, 1.5 * H], [0.0, -0.01, 3 * H]])
    h2 = D.settled_bed_height(np.vstack([p, bouncers]), d, R)
    assert abs(h2 - h) < 0.1 * d
    # a heap: the surface rises linearly from the wall to the axis: median height returned
    p3 = p.copy()
    rr = np.hypot(p3[:, 0], p3[:, 1])
    top = H + 0.01 * (1 - rr / R)
    p3[:, 2] = p3[:, 2] / H * (top - d / 2)
    h3 = D.settled_bed_height(p3, d, R)
    assert H < h3 < H + 0.01
    # flat-lying rods: the exact top uses the axis; the default is an upper bound
    L = 3 * d
    flat = np.tile([1.0, 0.0, 0.0], (p.shape[0], 1))
    exact = D.settled_bed_height(p, L, R, axes=flat, diameters=d, wall_margin=d)
    upper = D.settled_bed_height(p, L, R, wall_margin=d)
    assert upper - exact == pytest.approx((L - d) / 2, rel=1e-9)


def test_packing_fraction_in_central_slab():
    d, R, H = 0.002, 0.03, 0.06
    n = 200_000
    p = _random_column(n, R, H, d, seed=1)
    v = np.full(n, 1.0e-9)
    phi_true = n * 1e-9 / (np.pi * R * R * (H - d))  # centres uniform in z in [d/2, H - d/2]
    phi = D.packing_fraction_settled(p, v, R, H, margin=2 * d)
    assert phi == pytest.approx(phi_true, rel=0.01)
    # a dense wall layer and base layer are excluded by the margin
    extra = np.column_stack([np.full(5000, R - 0.5 * d), np.zeros(5000), np.linspace(0, H, 5000)])
    phi2 = D.packing_fraction_settled(np.vstack([p, extra]), np.full(n + 5000, 1e-9), R, H, 2 * d)
    assert phi2 == pytest.approx(phi, rel=1e-12)
    with pytest.warns(UserWarning, match="too small"):
        thin = D.packing_fraction_settled(p, v, R, 3 * d, margin=2 * d)
    assert thin == pytest.approx(phi_true, rel=0.05)  # margins reduced to 0.75 d (z), still uniform
    with pytest.raises(ValueError):
        D.packing_fraction_settled(p, v, R, 0.0, margin=d)
    assert D.fill_mass(0.144, 0.144, 0.6, 1120.0) == pytest.approx(
        0.6 * 1120 * np.pi * 0.144**3 / 4)
