"""Adaptive repeats (issue #22 item 8): the stopping rule on synthetic per-run ratios, and whole campaigns with the
fake runner — the seeds planned, stopping.csv, resume to the same seeds, status and dry run."""

from __future__ import annotations

import math
import os

import numpy as np
import pandas as pd
import pytest

from silowf.campaign import load_campaign, run_campaign
from silowf.campaign.adaptive import (STOPPING_COLUMNS, STOPPING_CSV, StopReason, ci95, decide, plan, run_ratio)
from silowf.campaign.schema import AdaptiveRepeats
from silowf.campaign.store import Store
from silowf.campaign.trend import trend_verdict
from silowf.rundir import RunStatus, read_summary

from camphelp import FAKE, FAKE_OPTIONS, cli_env, read_log, run_cli


def rule(lo=3, hi=16, target=0.05, step=1) -> AdaptiveRepeats:
    return AdaptiveRepeats(min=lo, max=hi, until_ci_halfwidth=target, step=step)


def half_width(ratios) -> float:
    _, lo, hi, _ = trend_verdict(ratios)
    return (hi - lo) / 2


def sequential(ratios, r: AdaptiveRepeats):
    """What a campaign does: run the planned seeds, one outcome at a time, re-deciding from what is done."""
    done: list[float] = []
    while True:
        d = decide(done, r)
        if d.reason is not StopReason.RUNNING:
            return d
        assert d.n_seeds > len(done)
        done.append(ratios[len(done)])


def test_tight_case_stops_at_its_floor():
    d = decide([1.10, 1.11, 1.09, 1.5, 0.7], rule())
    assert (d.n_seeds, d.reason, d.n_ratios) == (3, StopReason.TARGET, 3)
    assert d.ratio_mean == pytest.approx(1.10) and d.ci95_halfwidth == pytest.approx(half_width([1.10, 1.11, 1.09]))
    assert d.ci95_halfwidth <= 0.05


def test_noisy_case_gets_seeds_until_the_half_width_is_reached():
    rng = np.random.default_rng(2)  # this draw needs 10 seeds
    ratios = list(1.12 + 0.06 * rng.standard_normal(16))
    d = decide(ratios, rule())
    # independently: the first n ≥ 3 at which the t interval's half-width is at most 0.05
    first = next(n for n in range(3, 17) if half_width(ratios[:n]) <= 0.05)
    assert 3 < first < 16
    assert (d.n_seeds, d.reason) == (first, StopReason.TARGET)
    assert d.ci95_halfwidth <= 0.05 < half_width(ratios[:first - 1])
    assert sequential(ratios, rule()) == d


def test_a_case_that_never_settles_stops_at_the_cap():
    ratios = [0.8, 1.4] * 8  # half-width ≈ 0.16 at 16 seeds
    d = decide(ratios, rule())
    assert (d.n_seeds, d.reason, d.n_ratios) == (16, StopReason.CAP, 16)
    assert d.ci95_halfwidth == pytest.approx(half_width(ratios)) and d.ci95_halfwidth > 0.05
    assert sequential(ratios, rule()) == d


def test_seeds_without_a_ratio_count_as_seeds_and_never_loop():
    nan = math.nan
    # every run clogs: stopped at the floor, not run to the cap
    d = decide([nan] * 16, rule())
    assert (d.n_seeds, d.reason, d.n_ratios) == (3, StopReason.NO_RATIO, 0) and math.isnan(d.ci95_halfwidth)
    # two of three without a ratio: more than half
    assert decide([1.1, nan, nan, 1.1, 1.1], rule()).reason is StopReason.NO_RATIO
    # one of three: the interval is computed from the others, the missing seed counts towards the cap
    d = decide([1.1, nan, 1.105, 1.102, 1.101, 1.103], rule(hi=5, target=1e-9))
    assert (d.n_seeds, d.reason, d.n_ratios) == (5, StopReason.CAP, 4)
    assert d.ci95_halfwidth == pytest.approx(half_width([1.1, 1.105, 1.102, 1.101]))
    # at the cap with fewer than two ratios (and no majority of missing ones before): "no ratio"
    assert decide([1.1, nan], rule(lo=2, hi=2)).reason is StopReason.NO_RATIO
    # an infinite stream of missing ratios interleaved with noise terminates within the cap
    for seed in range(5):
        rng = np.random.default_rng(seed)
        ratios = [nan if rng.random() < 0.4 else 1 + rng.normal(0, 0.2) for _ in range(20)]
        d = sequential(ratios, rule(hi=20, target=1e-3))
        assert 3 <= d.n_seeds <= 20 and d.reason is not StopReason.RUNNING


def test_undone_seeds_hold_the_decision_and_later_seeds_are_never_looked_at():
    ratios = [0.8, 1.4, 1.0, 1.2, 1.1, 0.9]
    for d in (decide([], rule()), decide([None] * 16, rule())):
        assert (d.n_seeds, d.reason, d.n_ratios) == (3, StopReason.RUNNING, 0) and math.isnan(d.ratio_mean)
    d = decide([0.8, 1.4, None, 1.0], rule())
    assert (d.n_seeds, d.reason, d.n_ratios) == (3, StopReason.RUNNING, 2)
    d = decide(ratios[:3], rule())  # three done, too wide: the fourth is planned
    assert (d.n_seeds, d.reason) == (4, StopReason.RUNNING)
    # a finished prefix decides alone: what lies beyond the plan (another target's runs, say) does not matter
    tight = [1.10, 1.11, 1.09]
    assert decide(tight + [5.0, None, math.nan], rule()) == decide(tight, rule())


def test_step_adds_seeds_in_batches_up_to_the_cap():
    wide = [0.8, 1.4] * 8
    assert decide(wide[:3], rule(step=4)).n_seeds == 7
    assert decide(wide[:7], rule(step=4)).n_seeds == 11
    assert decide(wide[:15], rule(step=4)).n_seeds == 16  # 3, 7, 11, 15, then the cap
    d = decide(wide, rule(step=4))
    assert (d.n_seeds, d.reason) == (16, StopReason.CAP)
    assert decide(wide, rule(lo=4, hi=4)).n_seeds == 4  # min = max: a fixed count


def test_ci95_matches_trend_verdict():
    n, mean, half = ci95([1.0, 1.2, math.nan, 1.1])
    assert (n, mean) == (3, pytest.approx(1.1)) and half == pytest.approx(half_width([1.0, 1.2, 1.1]))


# ---------------------------------------------------------------------------------------------------
# Campaigns with the fake runner: spheres give ratio 1.0 exactly (half-width 0), rods ≈ 1.14 with a seed
# dependence of ≈ 0.3 % (tests/campaign/fakerun.py), restitution 0.55 makes the engine fail.

ADAPTIVE = """
    base: scenes/tiny.yaml
    sweeps:
      - name: spheres
        repeats: {min: 2, max: 4, until_ci_halfwidth: 0.05}
      - name: rods
        set: {grains.shape: rod, grains.aspect_ratio: 3}
        repeats: {min: 3, max: 6, until_ci_halfwidth: TARGET}
      - name: broken
        set: {contact.restitution: 0.55}
        repeats: {min: 2, max: 4, until_ci_halfwidth: 0.05}
      - name: fixed
        set: {silo.orifice_diameter: "4.5 d*"}
"""


@pytest.fixture(scope="module")
def rod_ratios(tmp_path_factory):
    """The fake runner's trend ratio of the rod case's seeds 1001–1006 (its ratio depends on the seed)."""
    import fakerun
    from silowf.scene import scene_from_dict

    tmp = tmp_path_factory.mktemp("fake-rods")
    old = os.environ.get("FAKE_RUN_SLEEP")
    os.environ["FAKE_RUN_SLEEP"] = "0"
    try:
        out = []
        for k in range(6):
            scene = scene_from_dict({"name": "r", "engine": "liggghts", "seed": 1001 + k,
                                     "silo": {"diameter": "9 d*", "orifice_diameter": "5 d*"},
                                     "grains": {"shape": "rod", "aspect_ratio": 3, "diameter": "2.4 mm",
                                                "count": 100},
                                     "contact": {"stiffness_factor": 2.0e4}})
            fakerun.run_one(scene, tmp / str(k))
            out.append(run_ratio(tmp / str(k)))
        return out
    finally:
        if old is None:
            del os.environ["FAKE_RUN_SLEEP"]
        else:
            os.environ["FAKE_RUN_SLEEP"] = old


def rods_target(rod_ratios, n: int) -> tuple[float, int]:
    """A target met first at n seeds or a little earlier, and where the rule stops for it."""
    target = half_width(rod_ratios[:n]) * 1.0001
    stop = next(k for k in range(3, 7) if half_width(rod_ratios[:k]) <= target)
    assert 3 < stop <= n
    return target, stop


def _seeds_run(log) -> dict[str, int]:
    from collections import Counter
    return Counter(h for ev, h, _ in read_log(log) if ev == "start")


@pytest.mark.slow
def test_campaign_plans_seeds_by_the_rule_and_records_why_each_case_stopped(write_campaign, tmp_path, rod_ratios):
    target, n_rods = rods_target(rod_ratios, 5)
    p = write_campaign(ADAPTIVE.replace("TARGET", f"{target:.10g}"))
    c = load_campaign(p)
    assert len(c.runs) == 2 + 3 + 2 + 1 and len(c.reserve) == 2 + 3 + 2
    out = tmp_path / "out"
    log = tmp_path / "fake.log"
    env = cli_env(FAKE_RUN_LOG=str(log), FAKE_RUN_SLEEP="0")
    dry = run_cli(["campaign", "run", p, "-o", out, "--dry-run"], env=env)
    assert dry.returncode == 0, dry.stderr
    assert "campaign c: 8 runs" in dry.stdout
    assert dry.stdout.count("adaptive: up to 6 seeds; 3 planned (seeds 1001–1003)") == 1  # the rods
    assert dry.stdout.count("adaptive: up to 4 seeds; 2 planned (seeds 1001–1002)") == 2  # spheres, broken
    r = run_cli(["campaign", "run", p, "-o", out, "--runner", FAKE, "-q", "--max-parallel", "2"], env=env)
    assert r.returncode == 1, r.stderr  # the broken case's runs failed (the others ran)
    table = pd.read_csv(out / STOPPING_CSV)
    assert list(table.columns) == STOPPING_COLUMNS and len(table) == 3  # a fixed count is not an adaptive case
    by_case = {st["label"].split(":")[0]: st for st in table.to_dict("records")}
    sph, rods, broken = by_case["spheres"], by_case["rods"], by_case["broken"]
    assert (sph["n_seeds"], sph["reason"], sph["ratio_mean"], sph["ci95_halfwidth"]) == (2, "target reached", 1, 0)
    assert (rods["n_seeds"], rods["reason"], rods["n_ratios"]) == (n_rods, "target reached", n_rods)
    assert rods["ratio_mean"] == pytest.approx(np.mean(rod_ratios[:n_rods]), rel=1e-5)
    assert rods["ci95_halfwidth"] == pytest.approx(half_width(rod_ratios[:n_rods]), rel=1e-5)
    assert rods["seeds"] == " ".join(str(1001 + k) for k in range(n_rods)) and rods["max_seeds"] == 6
    assert (broken["n_seeds"], broken["reason"], broken["n_ratios"]) == (2, "no ratio", 0)
    # exactly the planned seeds ran, each once; summary.csv lists them
    started = _seeds_run(log)
    assert sum(started.values()) == len(started) == 2 + n_rods + 2 + 1
    assert set(pd.read_csv(out / "summary.csv")["run_id"]) == set(started)
    # status shows the plan from disk (and campaign report rewrites the table: test_adaptive_engine.py)
    st = run_cli(["campaign", "status", p, "-o", out], env=env)
    assert f"adaptive: up to 6 seeds; {n_rods} planned (seeds 1001–{1000 + n_rods})" in st.stdout
    assert st.stdout.count("no ratio") == 1 and "belong to no run" not in st.stdout
    assert f"campaign c: {len(started)} runs — {len(started) - 2} finished" in st.stdout


RODS = """
    base: scenes/tiny.yaml
    set: {grains.shape: rod, grains.aspect_ratio: 3}
    repeats: {min: 3, max: 6, until_ci_halfwidth: TARGET}
"""


@pytest.mark.slow
def test_an_interrupted_campaign_resumes_to_the_same_seeds(write_campaign, tmp_path, rod_ratios, monkeypatch):
    import fakerun
    from silowf import atomic

    monkeypatch.setenv("FAKE_RUN_SLEEP", "0")
    target, n_rods = rods_target(rod_ratios, 5)
    c = load_campaign(write_campaign(RODS.replace("TARGET", f"{target:.10g}")))
    rods = sorted(c.runs + c.reserve, key=lambda r: r.repeat)
    # the campaign stopped part way: the floor finished, the 4th seed left mid-run (its process died)
    out = tmp_path / "out"
    store = Store(out)
    store.write_plan(c, {})
    for r in rods[:4]:
        fakerun.run_one(r.scene, store.run_dir(r.run_id), overwrite=True)
    s = read_summary(store.run_dir(rods[3].run_id))
    s.update(status=RunStatus.RUNNING.value)
    atomic.write_json(store.run_dir(rods[3].run_id) / "summary.json", s)
    assert store.state(rods[3].run_id).state == "interrupted"
    mid = plan(c, store).stops[0].decision
    assert (mid.n_seeds, mid.reason, mid.n_ratios) == (4, StopReason.RUNNING, 3)
    # resumed: the interrupted seed is redone and the rule goes on from there, to the seeds it needs
    run_campaign(c, out, FAKE_OPTIONS)
    done = plan(c, store)
    assert [r.run_id for r in done.campaign.runs] == [r.run_id for r in rods[:n_rods]]
    assert done.stops[0].decision.reason is StopReason.TARGET
    assert all(store.state(r.run_id).state == "finished" for r in rods[:n_rods])
    assert not store.run_dir(rods[n_rods].run_id).exists()  # a seed past the target is never run
    assert pd.read_csv(out / STOPPING_CSV)["n_seeds"].tolist() == [n_rods]


@pytest.mark.slow
def test_the_dask_executor_adds_seeds_the_same_way(write_campaign, tmp_path, rod_ratios, monkeypatch):
    distributed = pytest.importorskip("distributed")
    monkeypatch.setenv("FAKE_RUN_SLEEP", "0")
    target, n_rods = rods_target(rod_ratios, 5)
    c = load_campaign(write_campaign(RODS.replace("TARGET", f"{target:.10g}")))
    out = tmp_path / "out"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None,
                                  resources={"cores": 2}) as cluster, distributed.Client(cluster) as client:
        res = run_campaign(c, out, FAKE_OPTIONS, client=client)
    assert res.ok and len(res.finished_now) == n_rods
    stop = pd.read_csv(out / STOPPING_CSV).iloc[0]
    assert (stop["n_seeds"], stop["reason"]) == (n_rods, "target reached")
