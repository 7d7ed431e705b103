"""The primary trend test (trend.csv): band placement per run, the t interval over the seeds, the verdict."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from silowf.campaign import load_campaign, write_report
from silowf.campaign.trend import (EARLY_OFFSET, FINAL_MARGIN, TREND_BAND, TREND_COLUMNS, final_transient_onset,
                                  t_quantile_95, trend_bands, trend_verdict)

from camphelp import SPHERES_AND_RODS, fill_runs

RESIDUAL = 0.12  # m/m_Dsilo left in the silo (the residual heap) by every synthetic run


def curve(top: float, onset: float, rise: float, seed: int = 0, noise: float = 0.02, opening: float = 0.08,
          drop_to: float | None = None):
    """A synthetic run's (m/m_Dsilo, flow rate) sampled uniformly in time, as flow_vs_mass returns it: a start
    rising from half the rate over `opening` below the top, then a rate changing linearly by the fraction
    `rise` from the top to `onset`, then the final drop, linear to zero at RESIDUAL (or a record stopped at
    m = drop_to, before any drop); 2 % noise correlated over ~20 samples (the analysis' smoothing)."""
    rng = np.random.default_rng(seed)

    def rate(m):
        r = 1000.0 * (1 + rise * (top - np.clip(m, onset, top)) / (top - onset))
        r *= np.clip(0.5 + 0.5 * (top - m) / opening, None, 1.0)
        return r * np.clip((m - RESIDUAL) / (onset - RESIDUAL), 0.0, 1.0)

    m, dt, out = top, 2e-3, []
    while m > RESIDUAL + 1e-3 and (drop_to is None or m > drop_to) and len(out) < 200_000:
        out.append(m)
        m -= max(rate(m), 2.0) * dt / 2000.0  # 2000 grains per m_Dsilo; a trickle at the end
    m = np.array(out)
    e = np.convolve(rng.normal(size=m.size + 40), np.ones(20) / np.sqrt(20), mode="same")[20:-20]
    return m, rate(m) * (1 + noise * e)


def test_t_quantiles_for_two_to_four_seeds():
    assert t_quantile_95(2) == pytest.approx(12.71, abs=5e-3)
    assert t_quantile_95(3) == pytest.approx(4.303, abs=5e-4)
    assert t_quantile_95(4) == pytest.approx(3.182, abs=5e-4)


def test_verdict_rule():
    assert TREND_BAND == 0.10
    mean, lo, hi, v = trend_verdict([1.05, 1.25])  # two noisy seeds: 1.15 ± 12.71 × 0.1
    assert mean == pytest.approx(1.15) and hi - mean == pytest.approx(12.706 * 0.1, rel=1e-3) and v == "undetermined"
    assert trend_verdict([1.30, 1.32, 1.28])[3] == "increasing"
    assert trend_verdict([0.70, 0.72, 0.69])[3] == "decreasing"
    assert trend_verdict([0.99, 1.01, 1.00, 1.00])[3] == "constant"
    assert trend_verdict([1.08, 1.09, 1.10])[3] == "undetermined"  # 1.09 ± 0.025 reaches above 1.1
    assert trend_verdict([1.3])[3] == "undetermined"  # one seed has no interval
    assert trend_verdict([np.nan, 1.3, 1.31])[0] == pytest.approx(1.305)  # runs without a ratio do not count


@pytest.mark.parametrize("onset", [0.3, 0.55, 0.9])
@pytest.mark.parametrize("rise", [0.4, 0.0, -0.3])
def test_final_onset_is_found_per_run_and_the_bands_avoid_both_transients(onset, rise):
    """Final drops starting at m/m_Dsilo = 0.3, 0.55, 0.9 under a rising, flat and falling rate: the onset is
    found within 0.02, the late band starts FINAL_MARGIN above it, the early band ends below the slow start,
    and the ratio is the law's ratio of the band means (within 3 %: the end of the start leaks into the early
    band of a falling curve, whose median is lower)."""
    top = 2.0
    m, q = curve(top, onset, rise)
    steady = m < top - 0.1
    assert final_transient_onset(m[steady], q[steady]) == pytest.approx(onset, abs=0.02)
    b = trend_bands(m, q)
    assert b.final_onset == pytest.approx(onset, abs=0.02)
    assert b.late[0] == pytest.approx(b.final_onset + FINAL_MARGIN) and b.late[0] > onset + 0.02  # after the drop
    assert b.early[1] == b.opening_end <= top - EARLY_OFFSET
    if rise >= 0:  # the start rises to 90 % of the (median) rate at 0.064 below the top
        assert b.opening_end < top - 0.06
    assert b.early[0] - b.late[1] == pytest.approx(2 * (b.late[1] - b.late[0]))  # bands: the interval's end quarters
    want = (1 + rise * (top - np.mean(b.late)) / (top - onset)) / (1 + rise * (top - np.mean(b.early)) / (top - onset))
    assert b.ratio == pytest.approx(want, rel=0.03)


def test_a_record_without_its_final_drop_uses_its_end():
    m, q = curve(2.0, 0.4, 0.2, drop_to=0.6)  # stopped by the time limit at m/m_Dsilo = 0.6, still steady
    assert final_transient_onset(m, q) == pytest.approx(m.min())
    b = trend_bands(m, q)
    assert b.late[0] == pytest.approx(m.min() + FINAL_MARGIN)


def test_a_slow_start_is_a_transient_not_a_rise():
    """Long rods starting slowly (half the rate, rising over 0.3 of m/m_Dsilo) and flat afterwards: constant."""
    ratios = [trend_bands(*curve(1.5, 0.4, 0.0, seed=s, opening=0.3)).ratio for s in range(3)]
    assert trend_verdict(ratios)[3] == "constant"


@pytest.mark.parametrize("rise, onset, verdict", [(0.4, 0.3, "increasing"), (0.0, 0.55, "constant"),
                                                  (-0.35, 0.4, "decreasing"), (0.4, 0.8, "increasing")])
def test_verdicts_of_three_seeds(rise, onset, verdict):
    ratios = [trend_bands(*curve(2.0, onset, rise, seed=s)).ratio for s in range(3)]
    assert trend_verdict(ratios)[3] == verdict


def test_two_noisy_seeds_are_undetermined():
    ratios = [trend_bands(*curve(1.2, 0.35, rise, seed=s, noise=0.15)).ratio for s, rise in ((1, 0.05), (2, 0.3))]
    mean, lo, hi, v = trend_verdict(ratios)
    assert lo < 1 < 1 + TREND_BAND < hi and v == "undetermined"


@pytest.mark.slow
def test_report_writes_trend_csv(write_campaign, tmp_path, monkeypatch):
    """Spheres (fake flow rate flat) and rods (rising linearly by ≈ 20 % from m/m_Dsilo = 5 to 0, no final drop
    in the fake's record): one row per case with the columns of the test and the band edges used."""
    monkeypatch.setenv("FAKE_RUN_SLEEP", "0.01")
    p = write_campaign(SPHERES_AND_RODS + "repeats: 3\n")
    c = load_campaign(p)
    out = tmp_path / "out"
    fill_runs(c, out)
    files = {f.name for f in write_report(c, out)}
    assert {"trend.csv", "trend_runs.csv"} <= files
    t = pd.read_csv(out / "figures" / "trend.csv")
    assert list(t.columns[:8]) == ["case", "engine", "contact_model", "n_seeds", "ratio_mean", "ci95_low",
                                   "ci95_high", "verdict"] and list(t.columns) == TREND_COLUMNS
    assert len(t) == 2 and (t["n_seeds"] == 3).all() and t["contact_model"].isna().all()  # not a reference run
    assert sorted(t["verdict"]) == ["constant", "increasing"]
    runs = pd.read_csv(out / "figures" / "trend_runs.csv")
    assert len(runs) == 6
    for _, r in runs.iterrows():  # no final drop: the steady interval runs to the end of the record (m = 0)
        assert r["final_onset"] == pytest.approx(0.0, abs=1e-9) and r["late_lo"] == pytest.approx(FINAL_MARGIN)
        assert r["early_hi"] == pytest.approx(5.0 - EARLY_OFFSET)
