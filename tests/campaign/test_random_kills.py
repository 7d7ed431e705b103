"""The campaign process is SIGKILLed at random moments, again and again, then resumed (issue #9).

At the end every run is complete exactly once, no finished run was redone, and every output parses.
``SILOWF_KILL_LOOPS`` sets the number of kills (default 6; CI uses the default).
"""

from __future__ import annotations

import json
import os
import random
import signal
import time
from collections import Counter

import pandas as pd
import pytest

from silowf.campaign import load_campaign
from silowf.campaign.store import Store
from silowf.rundir import read_summary

from camphelp import FAKE, FOUR_ORIFICES, alive, cli_env, read_log, run_cli, start_cli

pytestmark = pytest.mark.fault


@pytest.mark.slow
def test_random_kill_loop(write_campaign, tmp_path):
    p = write_campaign(FOUR_ORIFICES + "repeats: 2\n")
    c = load_campaign(p)
    out = tmp_path / "out"
    log = tmp_path / "fake.log"
    env = cli_env(FAKE_RUN_LOG=str(log), FAKE_RUN_SLEEP="0.6")
    args = ["campaign", "run", p, "-o", out, "--runner", FAKE, "-q", "--max-parallel", "2"]
    rng = random.Random(20221036)
    kills = int(os.environ.get("SILOWF_KILL_LOOPS", "6"))
    finished_at: dict[str, float] = {}
    for _ in range(kills):
        proc = start_cli(args, env=env)
        time.sleep(rng.uniform(0.3, 2.0))
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        pids = {pid for _, _, pid in read_log(log)}
        deadline = time.monotonic() + 15
        while any(alive(x) for x in pids) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not any(alive(x) for x in pids), "orphaned workers outlived the campaign"
        for rid, st in Store(out).states(c).items():
            if st.state == "finished":
                t = read_summary(out / "runs" / rid)["started_unix"]
                assert finished_at.setdefault(rid, t) == t, "a finished run was redone"
    r = run_cli(args, env=env)
    assert r.returncode == 0, r.stderr
    done = Counter(h for e, h, _ in read_log(log) if e == "done")
    assert done == {x.run_id: 1 for x in c.runs}, "every run completes exactly once"
    for x in c.runs:
        s = json.loads((out / "runs" / x.run_id / "summary.json").read_text())
        assert s["status"] == "finished"
    table = pd.read_csv(out / "summary.csv")
    assert sorted(table["run_id"]) == sorted(x.run_id for x in c.runs)
    assert set(table["status"]) == {"finished"}
