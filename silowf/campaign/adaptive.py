"""Adaptive repeats: seeds added to a case until the primary trend test is precise enough (``stopping.csv``).

A case whose ``repeats`` is ``{min: 3, max: 16, until_ci_halfwidth: 0.05, step: 1}`` has the seeds
seed, seed + 1, … seed + max − 1 (:attr:`Campaign.reserve <silowf.campaign.spec.Campaign>` holds those past
``min``). Its plan starts with the first ``min``; whenever the planned seeds are all done (finished or failed),
:func:`decide` computes the primary trend test of :mod:`.trend` on them — per run the late/early flow-rate
ratio (:func:`~.trend.trend_bands`), over the runs the Student-t 95 % interval (:func:`~.trend.trend_verdict`)
— and adds ``step`` more seeds while the interval's half-width is above ``until_ci_halfwidth`` and fewer than
``max`` are planned. A run whose ratio cannot be computed (it clogged, its steady interval is shorter than
:data:`~.trend.MIN_STEADY`, it failed, it has no discharge.csv) is a seed with no ratio: it counts towards
``max`` and not towards the interval; the case stops ("no ratio") as soon as more than half of its planned
seeds have none, so a case that clogs every time stops at its floor instead of running to the cap.

The decision is recomputed from the runs on disk every time (:class:`SeedPlanner`), looking only at the first
n seeds when deciding whether to go beyond n: an interrupted campaign, resumed, plans the same seeds, and
``campaign status``/``--dry-run`` show the same plan as ``campaign run``. This module owns ``stopping.csv``
(:data:`STOPPING_CSV`, :data:`STOPPING_COLUMNS`): one row per adaptive case, why it stopped.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass, field, replace
from enum import Enum
from pathlib import Path
from typing import Sequence

import pandas as pd

from .. import atomic
from .schema import AdaptiveRepeats
from .spec import Campaign, RunSpec
from .store import Store
from .trend import finite_values, flow_vs_mass, trend_bands, trend_verdict

#: file name (under OUT_ROOT) and columns of the stopping table
STOPPING_CSV = "stopping.csv"
STOPPING_COLUMNS = ["case", "case_index", "label", "n_seeds", "n_ratios", "ratio_mean", "ci95_halfwidth",
                    "target", "max_seeds", "reason", "seeds"]
#: a run's flow curve needs this many samples for a ratio (as :func:`silowf.campaign.trend.trend` requires)
MIN_SAMPLES = 10


class StopReason(str, Enum):
    """Why an adaptive case has the seeds it has."""

    TARGET = "target reached"     # the 95 % CI half-width is at most the target
    CAP = "seed cap"              # max seeds planned and done, half-width still above the target
    NO_RATIO = "no ratio"         # more than half of the planned seeds (or all but one at the cap) lack a ratio
    RUNNING = "seeds to run"      # not decided yet: some planned seeds are not done


@dataclass(frozen=True)
class Decision:
    """The plan of one adaptive case: ``n_seeds`` planned (the first n of its seeds) and the trend test on the
    done ones among them (``ratio_mean`` and ``ci95_halfwidth`` dimensionless; NaN with fewer than two ratios)."""

    n_seeds: int
    reason: StopReason
    n_ratios: int
    ratio_mean: float
    ci95_halfwidth: float


def ci95(ratios: Sequence[float]) -> tuple[int, float, float]:
    """(number of finite ratios, their mean, the half-width of trend_verdict's 95 % interval)."""
    v = finite_values(ratios)
    mean, lo, hi, _ = trend_verdict(v)
    return int(v.size), mean, (hi - lo) / 2


def decide(outcomes: Sequence[float | None], rule: AdaptiveRepeats) -> Decision:
    """The rule, on the outcomes of a case's seeds in seed order: a ratio, NaN (done, no ratio) or None (not
    done). Starting from ``rule.min`` seeds: while the first n are all done, stop with "target reached" if the
    half-width ≤ ``until_ci_halfwidth``, "no ratio" if more than half of them have no ratio, "seed cap" (or
    "no ratio" with fewer than two ratios) at ``rule.max``; otherwise plan ``rule.step`` more (up to max).
    Terminates: n grows by at least one per pass and never beyond ``rule.max``."""
    n = min(rule.min, rule.max)
    while True:
        head = list(outcomes[:n])
        done = len(head) == n and all(x is not None for x in head)
        k, mean, half = ci95([x for x in head if x is not None])
        if not done:
            return Decision(n, StopReason.RUNNING, k, mean, half)
        if half <= rule.until_ci_halfwidth:  # NaN (fewer than two ratios) is never at the target
            reason = StopReason.TARGET
        elif 2 * (n - k) > n:
            reason = StopReason.NO_RATIO
        elif n >= rule.max:
            reason = StopReason.NO_RATIO if k < 2 else StopReason.CAP
        else:
            n = min(n + rule.step, rule.max)
            continue
        return Decision(n, reason, k, mean, half)


def run_ratio(run_dir: Path) -> float:
    """The trend test's per-run ratio of a finished run (NaN when its flow curve gives none)."""
    try:
        m, q = flow_vs_mass(run_dir)
    except (OSError, ValueError, KeyError):
        return math.nan
    return trend_bands(m, q).ratio if len(m) >= MIN_SAMPLES else math.nan


@dataclass(frozen=True)
class CaseStop:
    """One adaptive case's decision, with what identifies it."""

    case_id: str
    case_index: int
    label: str
    rule: AdaptiveRepeats
    decision: Decision
    seeds: tuple[int, ...]        # the planned seeds


@dataclass(frozen=True)
class SeedPlan:
    """``campaign``: the fixed cases' runs plus each adaptive case's planned seeds; ``stops``: one per
    adaptive case."""

    campaign: Campaign
    stops: list[CaseStop] = field(default_factory=list)


class SeedPlanner:
    """Plans the seeds of a campaign's adaptive cases from the runs on disk; the ratio of a finished run is
    read once per planner (a finished run does not change)."""

    def __init__(self, campaign: Campaign, store: Store):
        self.campaign = campaign
        self.store = store
        self._ratio: dict[str, float] = {}

    def outcome(self, run_id: str) -> float | None:
        st = self.store.state(run_id)
        if st.state == "failed":
            return math.nan
        if st.state != "finished":
            return None
        if run_id not in self._ratio:
            self._ratio[run_id] = run_ratio(self.store.run_dir(run_id))
        return self._ratio[run_id]

    def plan(self) -> SeedPlan:
        c = self.campaign
        if not c.adaptive:
            return SeedPlan(c)
        by_case: dict[str, list[RunSpec]] = collections.defaultdict(list)
        for r in c.runs + c.reserve:
            if r.case_id in c.adaptive:
                by_case[r.case_id].append(r)
        chosen: set[str] = set()
        stops = []
        for case_id, runs in by_case.items():
            runs.sort(key=lambda r: r.repeat)
            rule = c.adaptive[case_id]
            # a seed merged into another case's identical run is not this case's: the cap is what is left
            rule = rule.model_copy(update={"max": min(rule.max, len(runs)), "min": min(rule.min, len(runs))})
            d = decide([self.outcome(r.run_id) for r in runs], rule)
            planned = runs[:d.n_seeds]
            chosen.update(r.run_id for r in planned)
            stops.append(CaseStop(case_id, runs[0].case_index, runs[0].label, c.adaptive[case_id], d,
                                  tuple(r.seed for r in planned)))
        reserve = [r for r in c.reserve if r.run_id not in chosen]
        runs = sorted(c.runs + [r for r in c.reserve if r.run_id in chosen], key=lambda r: (r.case_index, r.repeat))
        return SeedPlan(replace(c, runs=runs, reserve=reserve), stops)


def plan(campaign: Campaign, store: Store) -> SeedPlan:
    """The campaign with its adaptive cases' seeds as decided from ``store`` (one planning pass)."""
    return SeedPlanner(campaign, store).plan()


def stopping_table(p: SeedPlan) -> pd.DataFrame:
    rows = [{"case": s.case_id, "case_index": s.case_index, "label": s.label, "n_seeds": s.decision.n_seeds,
             "n_ratios": s.decision.n_ratios, "ratio_mean": s.decision.ratio_mean,
             "ci95_halfwidth": s.decision.ci95_halfwidth, "target": s.rule.until_ci_halfwidth,
             "max_seeds": s.rule.max, "reason": s.decision.reason.value, "seeds": " ".join(map(str, s.seeds))}
            for s in p.stops]
    return pd.DataFrame(rows, columns=STOPPING_COLUMNS)


def write_stopping(p: SeedPlan, store: Store) -> Path | None:
    """OUT_ROOT/stopping.csv (atomic) when the campaign has adaptive cases; None otherwise."""
    if not p.stops:
        return None
    path = store.root / STOPPING_CSV
    with atomic.atomic_path(path) as tmp:
        stopping_table(p).to_csv(tmp, index=False, float_format="%.6g")
    return path


def describe(p: SeedPlan) -> list[str]:
    """One line per adaptive case for ``campaign status`` and ``campaign run --dry-run``."""
    out = []
    for s in p.stops:
        d = s.decision
        half = f"{d.ci95_halfwidth:.3g}" if math.isfinite(d.ci95_halfwidth) else "-"
        out.append(f"  case {s.case_index} ({s.label}): adaptive: up to {s.rule.max} seeds; {d.n_seeds} planned "
                   f"(seeds {s.seeds[0]}–{s.seeds[-1]}); CI half-width {half} from {d.n_ratios} ratio(s), "
                   f"target {s.rule.until_ci_halfwidth:g}: {d.reason.value}")
    return out
