"""The primary trend test of a campaign's flow curves (``trend.csv``): one test, fixed in code before the runs.

Per run, the ratio of the mean flow rates in a late and an early band of m/m_Dsilo placed inside the run's
steady interval — between the end of its opening transient and the onset of its final transient, found per
run by a two-segment fit (:func:`trend_bands`); per case, engine and contact model, the mean over the seeds
with a Student-t 95 % interval and a verdict by where that interval lies against 1 ± :data:`TREND_BAND`
(:func:`trend_verdict`). The flow curve of a run (:func:`flow_vs_mass`) and the bands' shared constants are
defined here and used by the secondary ratios of :mod:`silowf.studies.silo_discharge.bands`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from .. import stats

from .. import atomic
from ..rundir import DISCHARGE_CSV
from .figures import CASE_KEYS, case_keys
from .store import Store

#: flow-trend windows in m/m_Dsilo: early = the band of this width starting EARLY_OFFSET below the run's
#: initial m/m_Dsilo (after the opening transient); late = a fixed band above the final drop (the residual
#: heap of a flat-bottomed silo takes the flow down from m/m_Dsilo ≈ 0.3, see docs/results.md)
EARLY_OFFSET, EARLY_WIDTH = 0.05, 0.2
LATE_WINDOW = (0.35, 0.55)


def flow_vs_mass(run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """(m/m_Dsilo, flow rate in grains/s) of a run's discharge.csv, rows outside the smoothing edge."""
    d = pd.read_csv(run_dir / DISCHARGE_CSV, usecols=["m_over_mDsilo", "flow_rate_grains_per_s", "edge_affected"])
    d = d[~d["edge_affected"].astype(bool)].dropna()
    return d["m_over_mDsilo"].to_numpy(float), d["flow_rate_grains_per_s"].to_numpy(float)


def ratio_or_nan(a: float, b: float) -> float:
    """a / b, NaN unless b > 0 (a band without flow)."""
    return a / b if b > 0 else math.nan


def finite_values(values) -> np.ndarray:
    """The finite entries of ``values`` as a float array."""
    v = np.asarray(list(values), float)
    return v[np.isfinite(v)]


#: δ of every trend verdict: a change of the flow rate by less than 10 % between two bands is "constant". The
#: paper classifies by eye (its text gives no number); 10 % is the discharge analysis' threshold for an
#: increasing peak/initial ratio (``increasing_threshold`` 1.1, the paper's figures 4(c) and 8), and about
#: what two seeds of a few thousand grains resolve. Secondary rule (:func:`trend_regime`, the ratios of
#: ``flow_trend``): from the repeats' values (mean m, standard error se) "increasing" or "decreasing" when m
#: differs from 1 by more than 2 se and by more than TREND_BAND, "constant" when m ± 2 se lies within
#: 1 ± TREND_BAND, else — or with fewer than two repeats — "undetermined". The primary rule is
#: :func:`trend_verdict`.
TREND_BAND = 0.10


#: the knee fit of :func:`final_transient_onset` works on the curve averaged in bins of this width of m/m_Dsilo
#: (uniform in m: the trickle of the last grains, many samples at one m/m_Dsilo, counts once)
FIT_BIN = 0.01
#: the knee is the final transient's onset when the fitted drop below it reaches less than this fraction of the
#: knee's flow rate by the end of the record (a residual heap stops the flow); otherwise the record has no
#: final drop (a discharge stopped by its time limit) and the steady interval runs to its end
FINAL_DROP_FRACTION = 0.5
#: the steady interval ends this far (m/m_Dsilo) above the knee: a drop that bends smoothly starts a little above
#: the knee of the two straight segments fitted to it
FINAL_MARGIN = 0.05
#: the opening transient ends where the flow rate first reaches this fraction of the median rate of the
#: curve (binned in m/m_Dsilo, so the median is that of the bed, not of the slow end), and EARLY_OFFSET below
#: the top of the curve at the earliest: a slow start of long rods is a transient, a top already within
#: 1 − OPEN_FRACTION of the median rate is part of the trend
OPEN_FRACTION = 0.9
#: each band covers this fraction of the steady interval, one at each end (so they are half an interval apart)
BAND_FRACTION = 0.25
#: a run whose steady interval is shorter than this (m/m_Dsilo) gives no ratio
MIN_STEADY = 0.2


def _binned(m: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(bin centres ascending, mean q per bin) over FIT_BIN-wide bins of m that hold samples."""
    k = np.floor(m / FIT_BIN).astype(np.int64)
    keys, inv = np.unique(k, return_inverse=True)
    y = np.bincount(inv, weights=q) / np.bincount(inv)
    return (keys + 0.5) * FIT_BIN, y


def final_transient_onset(m: np.ndarray, q: np.ndarray) -> float:
    """m/m_Dsilo at which the final transient of a flow curve q(m) starts: the knee m_k of the continuous
    two-segment fit q ≈ a + b (m − m_k) + c min(m − m_k, 0) (least squares over the FIT_BIN bins of m, m_k
    scanned over the bins with at least three on each side) when the fitted drop reaches less than
    FINAL_DROP_FRACTION a by the lowest bin; otherwise the lowest m of the record (no final drop in it)."""
    x, y = _binned(np.asarray(m, float), np.asarray(q, float))
    if x.size < 8:
        return float(np.min(m))
    best = (math.inf, 0.0, np.zeros(3))
    for xk in x[3:-3]:
        A = np.column_stack([np.ones_like(x), x - xk, np.minimum(x - xk, 0.0)])
        coef, *_ = np.linalg.lstsq(A, y, rcond=None)
        sse = float(np.sum((A @ coef - y) ** 2))
        if sse < best[0]:
            best = (sse, float(xk), coef)
    _, xk, (a, b, c) = best
    end = a + (b + c) * (x[0] - xk)
    return xk if a > 0 and end < FINAL_DROP_FRACTION * a else float(np.min(m))


@dataclass(frozen=True)
class TrendBands:
    """The bands of one run (m/m_Dsilo) and their mean flow rates (grains/s): the steady interval is
    [final_onset + FINAL_MARGIN, opening_end]; ``ratio`` = late rate / early rate, NaN when the steady interval
    is shorter than MIN_STEADY."""

    top: float
    opening_end: float
    final_onset: float
    early: tuple[float, float]
    late: tuple[float, float]
    early_rate: float
    late_rate: float

    @property
    def ratio(self) -> float:
        return ratio_or_nan(self.late_rate, self.early_rate)


def trend_bands(m: np.ndarray, q: np.ndarray) -> TrendBands:
    """Band placement of the primary trend test for one run's flow curve (:func:`flow_vs_mass`): the opening
    transient (OPEN_FRACTION, EARLY_OFFSET), the final transient's onset (:func:`final_transient_onset`), and
    the early and late bands of BAND_FRACTION of the steady interval at its ends; band rates are the means of
    the samples in them (time-weighted: the band's mass over its duration)."""
    m, q = np.asarray(m, float), np.asarray(q, float)
    top = float(m.max())
    x, y = _binned(m, q)
    reached = x[y >= OPEN_FRACTION * np.median(y)]
    opening_end = min(top - EARLY_OFFSET, float(reached.max()))
    below = m <= opening_end
    onset = final_transient_onset(m[below], q[below]) if below.sum() > 1 else opening_end
    lo, hi = onset + FINAL_MARGIN, opening_end
    if hi - lo < MIN_STEADY:
        return TrendBands(top, opening_end, onset, (math.nan,) * 2, (math.nan,) * 2, math.nan, math.nan)
    w = BAND_FRACTION * (hi - lo)
    early, late = (hi - w, hi), (lo, lo + w)
    rate = [float(q[(m >= a) & (m <= b)].mean()) for a, b in (early, late)]
    return TrendBands(top, opening_end, onset, early, late, *rate)


def t_quantile_95(n: int) -> float:
    """Two-sided 95 % Student-t quantile for the mean of n values (n − 1 degrees of freedom): 12.71 for
    n = 2, 4.30 for 3, 3.18 for 4."""
    return float(stats.t.ppf(0.975, n - 1))


def trend_verdict(ratios) -> tuple[float, float, float, str]:
    """(mean, CI low, CI high, verdict) of one case's per-run ratios: mean ± t_quantile_95(n) s/√n; the
    verdict is "increasing" if the interval lies above 1 + TREND_BAND, "decreasing" if below 1 − TREND_BAND,
    "constant" if within [1 − TREND_BAND, 1 + TREND_BAND], else (or with fewer than two runs)
    "undetermined"."""
    v = finite_values(ratios)
    if v.size < 2:
        return (float(v.mean()) if v.size else math.nan), math.nan, math.nan, "undetermined"
    mean = float(v.mean())
    half = t_quantile_95(v.size) * float(v.std(ddof=1)) / math.sqrt(v.size)
    lo, hi = mean - half, mean + half
    if lo > 1 + TREND_BAND:
        verdict = "increasing"
    elif hi < 1 - TREND_BAND:
        verdict = "decreasing"
    elif lo >= 1 - TREND_BAND and hi <= 1 + TREND_BAND:
        verdict = "constant"
    else:
        verdict = "undetermined"
    return mean, lo, hi, verdict


_CONTACT_MODEL = re.compile(r"\(contact model (\d+)\)")


def contact_model_of(engine_version) -> int | None:
    """The contact-model revision in a reference run's ``engine_version`` ("… (contact model 3)"); None for
    the other engines, whose law is their own."""
    hit = _CONTACT_MODEL.search(engine_version) if isinstance(engine_version, str) else None
    return int(hit.group(1)) if hit else None


#: columns of trend.csv: the test's result, then the mean band edges and final-transient onset over the runs
#: (each run's own in trend_runs.csv), the runs' ratios, and the case's identifying columns
TREND_COLUMNS = ["case", "engine", "contact_model", "n_seeds", "ratio_mean", "ci95_low", "ci95_high", "verdict",
                 "early_lo", "early_hi", "late_lo", "late_hi", "final_onset", "ratios", *CASE_KEYS]
TREND_RUN_COLUMNS = ["case", "engine", "contact_model", "run_id", "seed", "top", "opening_end", "final_onset",
                     "early_lo", "early_hi", "late_lo", "late_hi", "early_rate_grains_per_s",
                     "late_rate_grains_per_s", "ratio"]


def trend(store: Store, df: pd.DataFrame, out: Path) -> list[Path]:
    """``trend.csv`` (one row per case, engine and contact model: runs of different contact models are never
    averaged together) and ``trend_runs.csv`` (one row per finished run with a readable discharge.csv)."""
    runs = []
    fin = df[df["status"] == "finished"]
    for _, r in fin.iterrows():
        try:
            m, q = flow_vs_mass(store.run_dir(r["run_id"]))
        except (OSError, ValueError, KeyError):
            continue
        if len(m) < 10:
            continue
        b = trend_bands(m, q)
        runs.append({"case": r["case_id"], "engine": r["engine"],
                     "contact_model": contact_model_of(r["engine_version"]), "run_id": r["run_id"],
                     "seed": r["seed"], "top": b.top, "opening_end": b.opening_end, "final_onset": b.final_onset,
                     "early_lo": b.early[0], "early_hi": b.early[1], "late_lo": b.late[0], "late_hi": b.late[1],
                     "early_rate_grains_per_s": b.early_rate, "late_rate_grains_per_s": b.late_rate,
                     "ratio": b.ratio})
    per_run = pd.DataFrame(runs, columns=TREND_RUN_COLUMNS).astype({"contact_model": "Int64"})
    rows = []
    for (case, engine, model), g in per_run.groupby(["case", "engine", "contact_model"], sort=False, dropna=False):
        ok = g[np.isfinite(g["ratio"].to_numpy(float))]
        mean, lo, hi, verdict = trend_verdict(ok["ratio"])
        keys = case_keys(case, fin[fin["case_id"] == case])
        rows.append({"case": case, "engine": engine, "contact_model": model, "n_seeds": len(ok), "ratio_mean": mean,
                     "ci95_low": lo, "ci95_high": hi, "verdict": verdict,
                     **{k: ok[k].mean() if len(ok) else math.nan
                        for k in ("early_lo", "early_hi", "late_lo", "late_hi", "final_onset")},
                     "ratios": " ".join(f"{x:.4f}" for x in ok["ratio"]),
                     **{k: keys[k] for k in CASE_KEYS}})
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "trend.csv", out / "trend_runs.csv"]
    for path, table in zip(paths, (pd.DataFrame(rows, columns=TREND_COLUMNS), per_run)):
        with atomic.atomic_path(path) as tmp:
            table.to_csv(tmp, index=False, float_format="%.6g")
    return paths
