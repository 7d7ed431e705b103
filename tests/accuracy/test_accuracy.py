"""Accuracy–cost study (issue #7): table/recommendation logic on synthetic numbers (fast) and the real
``--quick`` study end to end (LIGGGHTS + reference engine; a few minutes: slow)."""

from __future__ import annotations

import math

import pytest

from silowf.accuracy import study
from silowf.accuracy.cli import _cmd, register
from silowf.accuracy.config import AXES, BASE_SCENE, METRICS, default_config, quick_config
from silowf.accuracy.points import Point, build_points
from silowf.accuracy.recommend import parse_budget, recommend
from silowf.accuracy.report import err_cell
from silowf.accuracy.running import estimate_study
from silowf.accuracy.table import summarise
from silowf.errors import InputError


def _row(label, axis, kind, cost, peak, peak_unc, sig=True, group="L3"):
    r = {"group": group, "axis": axis, "label": label, "kind": kind, "cpu_s_per_sim_s": cost,
         "engine": "liggghts", "spheres_per_rod": 3, "stiffness_factor": 2e4, "dt_over_tc": 0.05}
    for k in METRICS:
        r[f"{k}_err"], r[f"{k}_unc"], r[f"{k}_significant"] = math.nan, math.nan, None
    r["peak_flow_err"], r["peak_flow_unc"], r["peak_flow_significant"] = peak, peak_unc, sig
    return r


def test_recommendation_is_cheapest_within_budget():
    table = [_row("truth: truth", "truth", "truth", 100.0, 0.0, 0.0),
             _row("resolution: 2", "resolution", "run", 5.0, 0.20, 0.01),
             _row("resolution: 3", "resolution", "run", 8.0, 0.03, 0.005),
             _row("resolution: 9", "resolution", "run", 20.0, 0.01, 0.005),
             _row("dt: 0.06", "dt", "run", 6.0, 0.04, 0.02, sig=False)]  # within budget but unsure
    txt = recommend(table, 0.05, "peak_flow")
    assert "resolution: 3" in txt and "8 CPU-s per simulated second" in txt and "truth costs 100" in txt
    # a tighter budget moves to the more expensive point
    assert "resolution: 9" in recommend(table, 0.025, "peak_flow")
    # nothing qualifies: says so and names the closest
    assert "no measured setting qualifies" in recommend(table, 0.001, "peak_flow")


def test_budget_parsing():
    assert parse_budget("5%") == pytest.approx(0.05)
    assert parse_budget("0.1") == pytest.approx(0.1)
    with pytest.raises(InputError):
        parse_budget("five")


def test_summarise_reports_noise_not_trend():
    cfg = quick_config()
    pts = [Point("truth", "truth", {}, 3, kind="truth"), Point("dt", 0.02, {}, 3)]
    rows = []
    for lab, axis, vals in (("truth: truth", "truth", [100, 110, 90]), ("dt: 0.02", "dt", [101, 111, 91])):
        for v in vals:
            rows.append({"group": "L3", "label": lab, "axis": axis, "status": "finished",
                         "peak_flow_rate_grains_per_s": v, "cpu_s_per_sim_s": 1.0})
    t = summarise(cfg, pts, rows, {})
    dt = t[1]
    assert dt["peak_flow_err"] == pytest.approx(0.01)
    assert dt["peak_flow_significant"] is False           # 1 % against a ±10 % spread: noise
    assert "(noise)" in err_cell(dt, "peak_flow")


def test_study_definition_and_estimate_under_two_hours(monkeypatch, tmp_path):
    monkeypatch.setenv("SILOWF_CACHE_DIR", str(tmp_path))  # the model's own throughput, not this host's history
    cfg = default_config()
    pts = build_points(cfg, AXES)
    est = estimate_study(cfg, pts)
    assert est["wall_s_2_cores"] < 2 * 3600
    axes = {p.axis for p in pts}
    assert {"resolution", "dt", "stiffness", "cg", "output", "ranks", "aspect", "truth"} <= axes
    ns = [p.value for p in pts if p.axis == "resolution"]
    assert [2, 3, 5, 9, 17] == [n for n in ns if isinstance(n, int)] and "exact" in ns
    # every point maps to run ids of its campaign; cg points reuse the base runs
    base = next(p for p in pts if p.axis == "base")
    assert all(p.run_ids for p in pts)
    assert all(p.run_ids == base.run_ids for p in pts if p.kind == "cg")


def test_cli_registers_bench_accuracy():
    import argparse
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="command")
    register(sub)
    a = p.parse_args(["bench", "accuracy", "--quick", "--budget", "3%", "-o", "x"])
    assert a.quick and a.budget == "3%" and a.output == "x" and a.func is _cmd


def test_cost_estimate_warns_far_outside_measured(capsys):
    from silowf.cost import print_estimate
    from silowf.scene import scene_from_dict
    base = dict(BASE_SCENE)
    sc = scene_from_dict({**base, "contact": {**base["contact"], "stiffness_factor": 1e7},
                          "time": {**base["time"], "dt_fraction": 0.002}})
    print_estimate(sc, "liggghts", 1)
    err = capsys.readouterr().err
    assert "CPU-s per simulated s" in err and "far outside" in err and "kn = 1e+07" in err


@pytest.mark.engine
@pytest.mark.slow
def test_quick_study_end_to_end(tmp_path):
    res = study(quick=True, out=tmp_path / "acc", quiet=True)
    out = res["out"]
    for f in ("accuracy_table.csv", "accuracy_table.md", "accuracy_runs.csv", "pareto.png", "recommendation.txt",
              "energy_drift.csv"):
        assert (out / f).is_file(), f
    table = {r["label"]: r for r in res["table"]}
    truth = table["truth: truth"]
    assert truth["finished"] == truth["runs"] == 2
    assert truth["peak_flow_mean"] > 0 and truth["cpu_s_per_sim_s"] > 0
    # every run finished; errors and costs are measured, with uncertainties
    assert all(r["status"] == "finished" for r in res["rows"]), [r for r in res["rows"] if r["status"] != "finished"]
    r3 = table["resolution: 2"]
    assert math.isfinite(r3["peak_flow_err"]) and math.isfinite(r3["peak_flow_unc"])
    assert math.isfinite(table["force: 3"]["force_err"])
    assert math.isfinite(table["dt: 0.02"]["energy_drift_err"])
    assert table["output: discharge"]["output_mib"] < table["output: grains/0.04s"]["output_mib"]
    assert res["recommendation"][0].startswith("for ≤ 5 % error in peak flow rate")
    # resumable: a second call reruns nothing and gives the same table
    again = study(quick=True, out=out, quiet=True)
    assert again["table"][0]["peak_flow_mean"] == truth["peak_flow_mean"]
