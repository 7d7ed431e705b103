"""Adaptive repeats end to end on the reference engine: a tiny sphere silo (230 grains, ≈ 25 s a run on 2 loaded
cores) whose seeds are planned from the real flow curves; the stopping table agrees with the rule applied to the
per-run ratios that ``campaign report`` writes to trend_runs.csv, and with trend.csv's interval."""

from __future__ import annotations

import pandas as pd
import pytest

from silowf.campaign import campaign_status, load_campaign
from silowf.campaign.adaptive import STOPPING_CSV, decide

from camphelp import run_cli

CAMPAIGN = """\
name: adaptive-ref
base:
  name: tiny-ref
  engine: reference
  seed: 2002
  silo: {diameter: 6 d*, orifice_diameter: 4 d*}
  grains: {shape: sphere, diameter: 2.4 mm, count: 230}
  contact: {stiffness_factor: 2.0e4}
  time: {max_settle_time: 0.6, max_discharge_time: 3.0, clog_time: 0.4, dump_interval: 0.1}
  measure: [discharge]
repeats: {min: 2, max: 3, until_ci_halfwidth: 0.05}
executor: {max_parallel: 2, wall_time_limit_s: 600, hang_timeout_s: 120}
"""


@pytest.mark.slow
def test_reference_engine_campaign_plans_seeds_from_its_flow_curves(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text(CAMPAIGN)
    out = tmp_path / "out"
    r = run_cli(["campaign", "run", f, "-o", out, "-q"], timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    c = load_campaign(f)
    written = (out / STOPPING_CSV).read_text()  # by campaign run; campaign report rewrites the same table
    (out / STOPPING_CSV).unlink()
    rep = run_cli(["campaign", "report", f, "-o", out], timeout=300)
    assert rep.returncode == 0, rep.stderr[-3000:]
    assert (out / STOPPING_CSV).read_text() == written
    stop = pd.read_csv(out / STOPPING_CSV).iloc[0]
    runs = pd.read_csv(out / "figures" / "trend_runs.csv").sort_values("seed")
    assert list(runs["seed"]) == [2002 + k for k in range(stop["n_seeds"])]  # the planned seeds, all run
    d = decide(list(runs["ratio"]), c.adaptive[next(iter(c.adaptive))])
    assert (d.n_seeds, d.reason.value, d.n_ratios) == (stop["n_seeds"], stop["reason"], stop["n_ratios"])
    assert stop["reason"] in ("target reached", "seed cap", "no ratio") and 2 <= stop["n_seeds"] <= 3
    if d.n_ratios >= 2:
        t = pd.read_csv(out / "figures" / "trend.csv").iloc[0]
        assert t["n_seeds"] == d.n_ratios and t["ratio_mean"] == pytest.approx(stop["ratio_mean"], rel=1e-5)
        assert (t["ci95_high"] - t["ci95_low"]) / 2 == pytest.approx(stop["ci95_halfwidth"], rel=1e-5)
    planned = campaign_status(c, out)
    assert len(planned) == stop["n_seeds"] and all(st.state == "finished" for st in planned.values())
    status = run_cli(["campaign", "status", f, "-o", out])
    assert f"adaptive: up to 3 seeds; {stop['n_seeds']} planned" in status.stdout and stop["reason"] in status.stdout
