"""Local executor with the fake runner: resume, failure isolation, concurrency, kill -9, summary values."""

from __future__ import annotations

import json
import os
import signal
import time
from collections import Counter
from pathlib import Path

import pandas as pd
import pytest

from silowf import atomic
from silowf.campaign import load_campaign, run_campaign
from silowf.campaign.store import Store
from silowf.rundir import read_summary

from camphelp import FAKE, FAKE_OPTIONS, FOUR_ORIFICES, alive, cli_env, fill_runs, read_log, run_cli, start_cli

GRID4 = """
    base: scenes/tiny.yaml
    grid:
      silo.orifice_diameter: ["4.5 d*", "5 d*"]
    repeats: 2
"""


def _run(c, out, **kw):
    return run_campaign(c, out, FAKE_OPTIONS, **kw)


def _started(out: Path, c) -> dict[str, float]:
    return {r.run_id: read_summary(Path(out) / "runs" / r.run_id)["started_unix"] for r in c.runs}


@pytest.mark.slow
def test_runs_all_then_resume_skips_finished(write_campaign, tmp_path, monkeypatch):
    log = tmp_path / "fake.log"
    monkeypatch.setenv("FAKE_RUN_LOG", str(log))
    monkeypatch.setenv("FAKE_RUN_SLEEP", "0.05")
    c = load_campaign(write_campaign(GRID4))
    out = c.default_out_root()
    assert out == c.path.parent / "c.out"
    res = _run(c, None)
    assert sorted(res.finished_now) == sorted(r.run_id for r in c.runs) and res.ok
    for r in c.runs:
        d = out / "runs" / r.run_id
        assert read_summary(d)["scene_hash"] == r.run_id and read_summary(d)["status"] == "finished"
    t1 = _started(out, c)
    res2 = _run(c, None)
    assert res2.finished_now == [] and sorted(res2.already) == sorted(t1)
    assert _started(out, c) == t1
    assert Counter(ev for ev, _, _ in read_log(log)) == {"start": 4, "done": 4}
    # adding repeats keeps the ids of the existing ones: only the new runs run
    c3 = load_campaign(write_campaign(GRID4.replace("repeats: 2", "repeats: 3")))
    assert set(t1) < {r.run_id for r in c3.runs}
    res3 = _run(c3, None)
    assert len(res3.finished_now) == 2 and len(res3.already) == 4
    assert {k: v for k, v in _started(out, c3).items() if k in t1} == t1


@pytest.mark.slow
def test_interrupted_and_dead_runs_are_redone_failed_only_on_request(write_campaign, tmp_path, monkeypatch):
    monkeypatch.setenv("FAKE_RUN_SLEEP", "0.05")
    c = load_campaign(write_campaign(GRID4))
    out = tmp_path / "out"
    _run(c, out)
    a, b, f, x = (r.run_id for r in c.runs)
    store = Store(out)
    t_before = _started(out, c)
    # a: interrupted; b: 'running' but nobody holds the lock (the process died); f: failed; x: finished
    for rid, status in ((a, "interrupted"), (b, "running"), (f, "failed")):
        s = read_summary(out / "runs" / rid)
        s.update(status=status, error=f"test says {status}")
        atomic.write_json(out / "runs" / rid / "summary.json", s)
    st = store.states(c)
    assert [st[r].state for r in (a, b, f, x)] == ["interrupted", "interrupted", "failed", "finished"]
    res = _run(c, out)
    assert sorted(res.finished_now) == sorted([a, b]) and list(res.skipped_failed) == [f]
    assert not res.ok
    t_after = _started(out, c)
    assert t_after[x] == t_before[x] and t_after[f] == t_before[f]
    assert t_after[a] > t_before[a] and t_after[b] > t_before[b]
    res = _run(c, out, retry_failed=True)
    assert res.finished_now == [f] and res.ok


@pytest.mark.slow
def test_a_failing_run_does_not_stop_the_others(write_campaign, tmp_path, monkeypatch):
    monkeypatch.setenv("FAKE_RUN_SLEEP", "0.05")
    p = write_campaign("""
        base: scenes/tiny.yaml
        grid:
          contact.restitution: [0.9, 0.55, 0.56, 0.8]
    """)
    out = tmp_path / "out"
    r = run_cli(["campaign", "run", p, "-o", out, "--runner", FAKE, "-q"])
    assert r.returncode == 1, r.stderr
    assert "2 of 4 runs did not finish" in r.stderr and "fake engine failure" in r.stderr
    df = pd.read_csv(out / "summary.csv")
    st = dict(zip(df["contact.restitution"], df["status"]))
    assert st == {0.9: "finished", 0.55: "failed", 0.56: "failed", 0.8: "finished"}
    err = dict(zip(df["contact.restitution"], df["error"]))
    assert "ERROR: fake engine failure" in err[0.55] and "ZeroDivisionError" in err[0.56]
    s = run_cli(["campaign", "status", p, "-o", out])
    assert s.returncode == 0 and "2 finished" in s.stdout and "2 failed" in s.stdout
    assert "fake engine failure" in s.stdout
    # without --retry-failed nothing is redone
    r2 = run_cli(["campaign", "run", p, "-o", out, "--runner", FAKE, "-q"])
    assert r2.returncode == 1 and "0 runs finished now" in r2.stdout and "--retry-failed" in r2.stderr


def test_summary_values_match_the_run_outputs(write_campaign, tmp_path, monkeypatch):
    monkeypatch.setenv("FAKE_RUN_SLEEP", "0.01")
    p = write_campaign("""
        base: scenes/tiny.yaml
        zip:
          grains.shape: [sphere, rod]
          grains.aspect_ratio: [1, 3]
          grains.spheres_per_rod: [1, 3]
        grid:
          silo.orifice_diameter: ["5 d*", 0.014]
        set: {silo.diameter: 12 d*}
    """)
    c = load_campaign(p)
    out = tmp_path / "out"
    fill_runs(c, out)
    from silowf.campaign import summary
    summary.write(c, Store(out))
    df = pd.read_csv(out / "summary.csv")
    pq = pd.read_parquet(out / "summary.parquet")
    assert list(pq["run_id"]) == list(df["run_id"]) == [r.run_id for r in c.runs]
    assert set(c.param_keys) <= set(df.columns)
    for r, row in zip(c.runs, df.to_dict("records")):
        s = json.loads((out / "runs" / r.run_id / "summary.json").read_text())
        for k in ("initial_flow_rate_grains_per_s", "peak_flow_rate_grains_per_s", "flow_rate_ratio",
                  "packing_fraction_settled", "wall_time_s", "cpu_time_s", "n_grains_inserted"):
            assert row[k] == pytest.approx(s[k], rel=1e-9), k
        assert row["flow_rate_classification"] == s["flow_rate_classification"]
        assert row["engine"] == "fake" and row["status"] == "finished"
        o = pd.read_csv(out / "runs" / r.run_id / "orifice_region.csv")
        sel = (o["time_s"] >= s["t_open_s"]) & (o["time_s"] <= s["t_end_s"])
        assert row["orifice_phi_mean"] == pytest.approx(o["phi"][sel].mean(), rel=1e-9)
        assert row["orifice_vz_mean_m_per_s"] == pytest.approx(o["vz_m_per_s"][sel].mean(), rel=1e-9)
        assert row["orifice_Ozz_mean"] == pytest.approx(0.3)
        assert row["L_over_d"] == pytest.approx(r.derived["L_over_d"])
        assert row["Dsilo_over_D"] == pytest.approx(r.derived["Dsilo_over_D"])
        assert row["D_over_d_star"] == pytest.approx(r.derived["D_over_d_star"])
    assert sorted(df["L_over_d"].round(6).unique()) == [1.0, 3.0]
    # the mixed column (strings and numbers) is written as text in both formats
    assert set(pq["silo.orifice_diameter"]) == {"5 d*", "0.014"}
    # pending runs appear with status pending once the campaign grows
    c2 = load_campaign(write_campaign(p.read_text().replace("0.014]", "0.014, 0.015]")))
    from silowf.campaign import summary
    _, _, df2 = summary.write(c2, Store(out))
    assert Counter(df2["status"]) == {"finished": 4, "pending": 2}
    assert df2[df2["status"] == "pending"]["initial_flow_rate_grains_per_s"].isna().all()


@pytest.mark.slow
def test_ranks_count_against_cores(write_campaign, tmp_path, monkeypatch):
    """With 2 ranks per run on 2 cores, runs never overlap; with 1 rank, 2 at once."""
    log = tmp_path / "fake.log"
    monkeypatch.setenv("FAKE_RUN_LOG", str(log))
    monkeypatch.setenv("FAKE_RUN_SLEEP", "0.4")
    three = GRID4.replace('["4.5 d*", "5 d*"]', '["4.5 d*"]').replace("repeats: 2", "repeats: 3")
    p = write_campaign(three + "    ranks_per_run: 2\n")
    c = load_campaign(p)
    _run(c, tmp_path / "o2", cores=2)
    ev = read_log(log)

    def max_overlap(events):
        n = m = 0
        for e, _, _ in events:
            n += 1 if e == "start" else -1
            m = max(m, n)
        return m
    assert max_overlap(ev) == 1
    log.unlink()
    c1 = load_campaign(write_campaign(three, name="c1.yaml"))
    _run(c1, tmp_path / "o1", cores=2)
    assert max_overlap(read_log(log)) == 2


def _wait_for(pred, timeout=60.0, step=0.05):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if pred():
            return True
        time.sleep(step)
    return False


@pytest.mark.slow
def test_kill_minus_9_then_rerun_finishes_exactly_the_missing_runs(write_campaign, tmp_path):
    p = write_campaign("""
        base: scenes/tiny.yaml
        grid:
          silo.orifice_diameter: ["4.5 d*", "5 d*", "5.5 d*"]
        repeats: 2
    """)
    c = load_campaign(p)
    out = tmp_path / "out"
    log = tmp_path / "fake.log"
    env = cli_env(FAKE_RUN_LOG=str(log), FAKE_RUN_SLEEP="1.5")
    proc = start_cli(["campaign", "run", p, "-o", out, "--runner", FAKE, "-q", "--max-parallel", "2"], env=env)
    # wait until two runs are done and two more have started
    assert _wait_for(lambda: sum(e == "done" for e, _, _ in read_log(log)) >= 2
                     and sum(e == "start" for e, _, _ in read_log(log)) >= 4)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    first = read_log(log)
    done1 = {h for e, h, _ in first if e == "done"}
    started1 = {h for e, h, _ in first if e == "start"}
    assert 2 <= len(done1) < 6 and started1 - done1
    worker_pids = {pid for _, _, pid in first}
    # orphans stop by themselves (they watch their parent) within a few seconds
    assert _wait_for(lambda: not any(alive(pid) for pid in worker_pids), timeout=15)
    t_done = {h: read_summary(out / "runs" / h)["started_unix"] for h in done1}
    states = Store(out).states(c)
    assert all(states[h].state == "finished" for h in done1)
    assert all(states[h].state == "interrupted" for h in started1 - done1)
    r = run_cli(["campaign", "run", p, "-o", out, "--runner", FAKE, "-q"], env=env)
    assert r.returncode == 0, r.stderr
    full = read_log(log)
    done = Counter(h for e, h, _ in full if e == "done")
    assert done == {rid: 1 for rid in (x.run_id for x in c.runs)}  # every run completed exactly once
    started2 = Counter(h for e, h, _ in full[len(first):] if e == "start")
    assert set(started2) == {x.run_id for x in c.runs} - done1  # finished runs were not redone
    assert {h: read_summary(out / "runs" / h)["started_unix"] for h in done1} == t_done
    assert all(st.state == "finished" for st in Store(out).states(c).values())


@pytest.mark.slow
def test_two_campaign_processes_share_the_work(write_campaign, tmp_path):
    p = write_campaign(FOUR_ORIFICES)
    c = load_campaign(p)
    out = tmp_path / "out"
    log = tmp_path / "fake.log"
    env = cli_env(FAKE_RUN_LOG=str(log), FAKE_RUN_SLEEP="0.8")
    args = ["campaign", "run", p, "-o", out, "--runner", FAKE, "-q", "--max-parallel", "1"]
    procs = [start_cli(args, env=env) for _ in range(2)]
    for pr in procs:
        _, err = pr.communicate(timeout=90)
        assert pr.returncode == 0, err
    starts = Counter(h for e, h, _ in read_log(log) if e == "start")
    assert starts == {r.run_id: 1 for r in c.runs}   # never twice, and every run once
    pids = {pid for _, _, pid in read_log(log)}
    assert len(pids) == 4
    assert all(st.state == "finished" for st in Store(out).states(c).values())


@pytest.mark.slow
def test_status_and_running_state(write_campaign, tmp_path, monkeypatch):
    monkeypatch.setenv("FAKE_RUN_SLEEP", "0.01")
    c = load_campaign(write_campaign(GRID4))
    out = tmp_path / "out"
    fill_runs(c, out)
    store = Store(out)
    rid = c.runs[0].run_id
    lock = store.lock(rid)
    assert lock.acquire()
    try:
        s = read_summary(out / "runs" / rid)
        s["status"] = "running"
        atomic.write_json(out / "runs" / rid / "summary.json", s)
        assert store.state(rid).state == "running"
        r = run_cli(["campaign", "status", c.path, "-o", out, "--json"])
        assert json.loads(r.stdout)["runs"][rid]["state"] == "running"
    finally:
        lock.release()
    assert store.state(rid).state == "interrupted"
    r = run_cli(["campaign", "status", c.path, "-o", out])
    assert "3 finished" in r.stdout and "1 interrupted" in r.stdout


def _start_slow_campaign(write_campaign, tmp_path, *extra: str):
    """GRID4 with 30 s fake runs, started by the CLI: (campaign, OUT_ROOT, fake log, process)."""
    p = write_campaign(GRID4)
    out, log = tmp_path / "out", tmp_path / "fake.log"
    env = cli_env(FAKE_RUN_LOG=str(log), FAKE_RUN_SLEEP="30")
    proc = start_cli(["campaign", "run", p, "-o", out, "--runner", FAKE, "-q", *extra], env=env)
    return load_campaign(p), out, log, proc


@pytest.mark.slow
def test_sigterm_stops_the_runs_in_progress_exit_4(write_campaign, tmp_path):
    c, out, log, proc = _start_slow_campaign(write_campaign, tmp_path)
    assert _wait_for(lambda: sum(e == "start" for e, _, _ in read_log(log)) >= 2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 4 and "will be redone" in err
    pids = {pid for _, _, pid in read_log(log)}
    assert not any(alive(pid) for pid in pids)
    states = Counter(st.state for st in Store(out).states(c).values())
    assert states == {"interrupted": 2, "pending": 2}
    assert "stopped by signal" in (Store(out).states(c)[next(h for e, h, _ in read_log(log))].error or "")


def test_a_second_sigterm_does_not_interrupt_recording_the_first(write_campaign, tmp_path):
    # the campaign's stop and the worker's parent watch may both signal a worker: the run must still be
    # recorded as stopped by the signal, not left 'running' for the next campaign to find dead
    _, out, log, proc = _start_slow_campaign(write_campaign, tmp_path, "--max-parallel", "1")
    try:
        assert _wait_for(lambda: any(e == "start" for e, _, _ in read_log(log)))
        _, rid, pid = next(x for x in read_log(log) if x[0] == "start")
        for _ in range(400):  # spread over the worker's handling of the first one
            try:
                os.kill(pid, signal.SIGTERM)
            except ProcessLookupError:
                break
            time.sleep(0.0005)
        assert _wait_for(lambda: not alive(pid), timeout=30)
        st = Store(out).state(rid)
        assert st.state == "interrupted" and "stopped by signal" in (st.error or ""), st
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=60)


def test_sweeping_the_engine_key_gives_one_engine_column(write_campaign, tmp_path, monkeypatch):
    # 'engine' is both a swept scene key and a result column of the summary
    monkeypatch.setenv("FAKE_RUN_SLEEP", "0.01")
    p = write_campaign("""
        base: scenes/tiny.yaml
        grid:
          engine: [liggghts, reference]
    """)
    c = load_campaign(p)
    out = tmp_path / "out"
    fill_runs(c, out)
    from silowf.campaign import summary
    summary.write(c, Store(out))
    df = pd.read_parquet(out / "summary.parquet")
    assert list(df.columns).count("engine") == 1 and len(df) == 2


SWEEPS3 = """
    base: scenes/tiny.yaml
    sweeps:
      - name: small
        grid: {silo.orifice_diameter: ["4.5 d*", "5 d*"]}
      - name: big
        set: {silo.orifice_diameter: "6 d*"}
        repeats: 2
      - name: small                      # a second block with the same name belongs to the same sweep
        set: {silo.orifice_diameter: "5.5 d*"}
"""


@pytest.mark.slow
def test_sweep_selection_runs_only_the_named_blocks_and_keeps_the_whole_plan(write_campaign, tmp_path):
    p = write_campaign(SWEEPS3)
    c = load_campaign(p)
    assert c.sweep_names() == ["small", "big"] and len(c.runs) == 5
    out = tmp_path / "out"
    log = tmp_path / "fake.log"
    env = cli_env(FAKE_RUN_LOG=str(log), FAKE_RUN_SLEEP="0.01")
    r = run_cli(["campaign", "run", p, "-o", out, "--runner", FAKE, "-q", "--sweep", "big"], env=env)
    assert r.returncode == 0, r.stderr
    big = {x.run_id for x in c.runs if x.sweep == "big"}
    assert {h for e, h, _ in read_log(log) if e == "done"} == big and len(big) == 2
    states = Store(out).states(c)
    assert {rid for rid, st in states.items() if st.state == "finished"} == big
    assert Counter(st.state for st in states.values()) == {"finished": 2, "pending": 3}
    # campaign.json and summary.csv still describe the whole campaign
    assert len(json.loads((out / "campaign.json").read_text())["runs"]) == 5
    table = pd.read_csv(out / "summary.csv")
    assert len(table) == 5
    # each row names its sweep block: the table can be filtered by sweep without parsing labels
    assert dict(zip(table["run_id"], table["sweep"])) == {x.run_id: x.sweep for x in c.runs}
    assert set(table.loc[table["status"] == "finished", "run_id"]) == set(table.loc[table["sweep"] == "big", "run_id"])
    # the rest runs later by resume, the 'big' runs are not redone
    r = run_cli(["campaign", "run", p, "-o", out, "--runner", FAKE, "-q", "--sweep", "small"], env=env)
    assert r.returncode == 0, r.stderr
    done = [h for e, h, _ in read_log(log) if e == "done"]
    assert len(done) == 5 and len(set(done)) == 5
    # an unknown name: exit 2, nothing run, the known names listed
    r = run_cli(["campaign", "run", p, "-o", out, "--runner", FAKE, "-q", "--sweep", "huge"], env=env)
    assert r.returncode == 2 and "'huge'" in r.stderr and "small, big" in r.stderr
    assert len([h for e, h, _ in read_log(log) if e == "done"]) == 5
