"""End to end with the real LIGGGHTS: campaigns/ci.yaml (4 tiny runs), resume, summary and report."""

from __future__ import annotations

import json
import shutil

import pandas as pd
import pytest

from silowf.campaign import load_campaign
from silowf.campaign.store import Store

from camphelp import ROOT, run_cli

pytestmark = [pytest.mark.engine]


@pytest.mark.slow
def test_ci_campaign_with_liggghts(tmp_path):
    camp = tmp_path / "campaigns"
    shutil.copytree(ROOT / "campaigns" / "scenes", camp / "scenes")
    shutil.copy(ROOT / "campaigns" / "ci.yaml", camp / "ci.yaml")
    c = load_campaign(camp / "ci.yaml")
    assert len(c.runs) == 4
    r = run_cli(["campaign", "run", camp / "ci.yaml", "-q"], timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    out = camp / "ci.out"
    states = Store(out).states(c)
    assert all(st.state == "finished" for st in states.values())
    df = pd.read_csv(out / "summary.csv")
    assert len(df) == 4 and (df["engine"] == "liggghts").all()
    for row in df.to_dict("records"):
        s = json.loads((out / "runs" / row["run_id"] / "summary.json").read_text())
        assert s["scene_hash"] == row["run_id"]
        assert row["n_grains_inserted"] == s["n_grains_inserted"] == 200
        assert row["initial_flow_rate_grains_per_s"] == pytest.approx(s["initial_flow_rate_grains_per_s"])
        assert row["packing_fraction_settled"] == pytest.approx(s["packing_fraction_settled"])
        assert row["wall_time_s"] > 0 and row["cpu_time_s"] > 0
        assert 0.3 < s["packing_fraction_settled"] < 0.75
    assert sorted(df["D_over_d_star"].round(6).unique()) == [4.5, 5.0]
    started = {rid: st.summary["started_unix"] for rid, st in states.items()}
    r2 = run_cli(["campaign", "run", camp / "ci.yaml", "-q"], timeout=120)
    assert r2.returncode == 0 and "0 runs finished now, 4 already finished" in r2.stdout
    assert {rid: st.summary["started_unix"] for rid, st in Store(out).states(c).items()} == started
    r3 = run_cli(["campaign", "report", camp / "ci.yaml"])
    assert r3.returncode == 0, r3.stderr
    assert (out / "figures" / "flow_rates_vs_D.png").exists()
    st = run_cli(["campaign", "status", camp / "ci.yaml"])
    assert "4 finished" in st.stdout


def _engines_under(root) -> list[int]:
    """PIDs of processes whose working directory lies under ``root`` (engines run in their run directory)."""
    import os
    root = str(root)
    pids = []
    for p in os.listdir("/proc"):
        if not p.isdigit():
            continue
        try:
            cwd = os.readlink(f"/proc/{p}/cwd")
            with open(f"/proc/{p}/stat") as f:
                if f.read().split(")")[-1].split()[0] == "Z":
                    continue
        except OSError:
            continue
        if cwd.startswith(root):
            pids.append(int(p))
    return pids


@pytest.mark.slow
def test_kill_9_leaves_no_engine_running_and_rerun_completes(tmp_path):
    import os
    import signal
    import time

    from camphelp import start_cli

    camp = tmp_path / "campaigns"
    shutil.copytree(ROOT / "campaigns" / "scenes", camp / "scenes")
    shutil.copy(ROOT / "campaigns" / "ci.yaml", camp / "ci.yaml")
    out = camp / "ci.out"
    proc = start_cli(["campaign", "run", camp / "ci.yaml", "-q"])
    t0 = time.monotonic()
    while not _engines_under(out / "runs") and time.monotonic() - t0 < 60:
        time.sleep(0.1)
    assert _engines_under(out / "runs"), "no engine started"
    time.sleep(1.0)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    t0 = time.monotonic()
    while _engines_under(out / "runs") and time.monotonic() - t0 < 20:
        time.sleep(0.2)
    assert not _engines_under(out / "runs"), "engines left running after kill -9 of the campaign"
    c = load_campaign(camp / "ci.yaml")
    states = Store(out).states(c)
    assert {st.state for st in states.values()} <= {"interrupted", "pending", "finished"}
    assert any(st.state == "interrupted" for st in states.values())
    r = run_cli(["campaign", "run", camp / "ci.yaml", "-q"], timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert all(st.state == "finished" for st in Store(out).states(c).values())
