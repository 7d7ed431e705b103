"""The reference engine's spheres against LIGGGHTS on one discharge (``campaigns/spheres-reference-validation.yaml``).

The test, fixed before the runs: per run the flow rate (grains/s) while the discharged count goes from
:data:`BAND` [0] to [1] of the grains (away from the opening and the final transient, and independent of where
each engine counts a grain); per engine the mean over the seeds with a Student-t 95 % interval; the difference
reference − LIGGGHTS with its Welch 95 % interval. The engines *agree* when that interval, relative to the
LIGGGHTS mean, lies within ±:data:`~silowf.campaign.trend.TREND_BAND`; they *differ* when it excludes 0; else
*undetermined*.

``python -m silowf.reference.validation OUT_ROOT`` prints the table of a finished campaign (its
``summary.csv`` and run directories).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .. import stats
from ..campaign.trend import TREND_BAND, t_quantile_95
from ..resolved import load_resolved
from ..rundir import DISCHARGE_CSV, RESOLVED_NAME, read_summary

#: the band of the discharged fraction of the grains over which a run's flow rate is measured
BAND = (0.2, 0.7)


def band_flow_rate(run_dir: Path, band: tuple[float, float] = BAND) -> float:
    """Grains/s while the discharged count of the run in ``run_dir`` goes from band[0] to band[1] of the grains
    inserted (crossing times interpolated linearly in ``discharge.csv``); NaN if it never reaches band[1]."""
    n = int(read_summary(run_dir)["n_grains_inserted"])
    grain_mass_kg = float(load_resolved(run_dir / RESOLVED_NAME).grains.mass_kg)
    d = pd.read_csv(run_dir / DISCHARGE_CSV, usecols=["time_s", "discharged_mass_kg"])
    count = np.maximum.accumulate(d["discharged_mass_kg"].to_numpy(float) / grain_mass_kg)
    lo, hi = band[0] * n, band[1] * n
    if count[-1] < hi:
        return math.nan
    t_lo, t_hi = (float(np.interp(c, count, d["time_s"].to_numpy(float))) for c in (lo, hi))
    return (hi - lo) / (t_hi - t_lo)


@dataclass(frozen=True)
class Interval:
    """A mean (or difference) with its 95 % interval, in the unit of the values."""

    value: float
    low: float
    high: float
    n: int


def t_interval(values) -> Interval:
    """Mean of ``values`` with the Student-t 95 % interval (n − 1 degrees of freedom)."""
    v = np.asarray(values, float)
    m = float(v.mean())
    if v.size < 2:
        return Interval(m, math.nan, math.nan, int(v.size))
    h = t_quantile_95(v.size) * float(v.std(ddof=1)) / math.sqrt(v.size)
    return Interval(m, m - h, m + h, int(v.size))


def welch_difference(a, b) -> Interval:
    """mean(a) − mean(b) with the Welch 95 % interval (Welch–Satterthwaite degrees of freedom)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    va, vb = a.var(ddof=1) / a.size, b.var(ddof=1) / b.size
    dof = (va + vb) ** 2 / (va**2 / (a.size - 1) + vb**2 / (b.size - 1))
    h = float(stats.t.ppf(0.975, dof)) * math.sqrt(va + vb)
    diff = float(a.mean() - b.mean())
    return Interval(diff, diff - h, diff + h, int(a.size + b.size))


def verdict(diff: Interval, reference_mean: float) -> str:
    """'agree' / 'differ' / 'undetermined' for a difference relative to ``reference_mean`` (rule above)."""
    lo, hi = diff.low / reference_mean, diff.high / reference_mean
    if -TREND_BAND <= lo and hi <= TREND_BAND:
        return "agree"
    if lo > 0 or hi < 0:
        return "differ"
    return "undetermined"


def compare(out_root: Path) -> pd.DataFrame:
    """Per engine: seeds, band flow rates, mean and interval; last row: reference − LIGGGHTS and the verdict."""
    runs = pd.read_csv(out_root / "summary.csv")
    runs = runs[runs["status"] == "finished"]
    rates = {e: [band_flow_rate(out_root / "runs" / r) for r in g["run_id"]] for e, g in runs.groupby("engine")}
    rows = []
    for engine, q in sorted(rates.items()):
        ci = t_interval(q)
        rows.append({"engine": engine, "n_seeds": ci.n, "rates_grains_per_s": " ".join(f"{x:.0f}" for x in q),
                     "mean_grains_per_s": ci.value, "ci95_low": ci.low, "ci95_high": ci.high, "verdict": ""})
    if {"reference", "liggghts"} <= rates.keys():
        diff = welch_difference(rates["reference"], rates["liggghts"])
        rows.append({"engine": "reference - liggghts", "n_seeds": diff.n, "rates_grains_per_s": "",
                     "mean_grains_per_s": diff.value, "ci95_low": diff.low, "ci95_high": diff.high,
                     "verdict": verdict(diff, float(np.mean(rates["liggghts"])))})
    return pd.DataFrame(rows)


def main(argv: list[str]) -> int:
    if len(argv) != 1 or not (Path(argv[0]) / "summary.csv").is_file():
        print("usage: python -m silowf.reference.validation OUT_ROOT (a campaign output with summary.csv)",
              file=sys.stderr)
        return 2
    print(compare(Path(argv[0])).to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
