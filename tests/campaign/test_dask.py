"""The Dask executor (same worker command, submitted as tasks) on a LocalCluster; jobqueue job scripts."""

from __future__ import annotations

from collections import Counter

import pandas as pd
import pytest

from silowf.campaign import load_campaign, run_campaign
from silowf.campaign.store import Store
from silowf.rundir import read_summary

from camphelp import FAKE, FAKE_OPTIONS, read_log, run_cli


@pytest.mark.slow
def test_dask_local_cluster_runs_resumes_and_isolates_failures(write_campaign, tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    log = tmp_path / "fake.log"
    monkeypatch.setenv("FAKE_RUN_LOG", str(log))
    monkeypatch.setenv("FAKE_RUN_SLEEP", "0.05")
    p = write_campaign("""
        base: scenes/tiny.yaml
        grid:
          contact.restitution: [0.9, 0.55, 0.8]
        repeats: 2
    """)
    c = load_campaign(p)
    out = tmp_path / "out"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None,
                                  resources={"cores": 2}) as cluster, distributed.Client(cluster) as client:
        res = run_campaign(c, out, FAKE_OPTIONS, client=client)
        assert len(res.finished_now) == 4 and len(res.failed) == 2
        assert all("fake engine failure" in m for m in res.failed.values())
        started = {r.run_id: (read_summary(out / "runs" / r.run_id) or {}).get("started_unix") for r in c.runs}
        res2 = run_campaign(c, out, FAKE_OPTIONS, client=client)
        assert res2.finished_now == [] and len(res2.already) == 4 and len(res2.skipped_failed) == 2
        assert {r.run_id: (read_summary(out / "runs" / r.run_id) or {}).get("started_unix") for r in c.runs} \
            == started
    done = Counter(h for e, h, _ in read_log(log) if e == "done")
    assert sorted(done.values()) == [1, 1, 1, 1]
    df = pd.read_csv(out / "summary.csv")
    assert Counter(df["status"]) == {"finished": 4, "failed": 2}
    assert Store(out).states(c)[c.runs[0].run_id].state == "finished"


@pytest.mark.slow
def test_dask_executor_from_the_cli_starts_its_own_local_cluster(write_campaign, tmp_path):
    pytest.importorskip("distributed")
    p = write_campaign("""
        base: scenes/tiny.yaml
        grid: {silo.orifice_diameter: ["4.5 d*", "5 d*"]}
    """)
    out = tmp_path / "out"
    r = run_cli(["campaign", "run", p, "-o", out, "--executor", "dask", "--runner", FAKE, "-q"], timeout=180)
    assert r.returncode == 0, r.stderr
    assert "2 runs finished now" in r.stdout
    assert (pd.read_csv(out / "summary.csv")["status"] == "finished").all()


@pytest.mark.slow
@pytest.mark.parametrize("kind, directive", [("slurm", "#SBATCH"), ("pbs", "#PBS")])
def test_dry_run_writes_the_jobqueue_script(write_campaign, tmp_path, kind, directive):
    pytest.importorskip("dask_jobqueue")
    p = write_campaign(f"""
        base: scenes/tiny.yaml
        grid: {{silo.orifice_diameter: ["4.5 d*", "5 d*"]}}
        ranks_per_run: 4
        cluster:
          kind: {kind}
          cores: 16
          processes: 2
          memory: 32GB
          walltime: "02:00:00"
          queue: short
          account: proj42
          jobs: 3
          job_script_prologue: ["module load liggghts"]
    """)
    out = tmp_path / "out"
    r = run_cli(["campaign", "run", p, "-o", out, "--executor", "dask", "--dry-run"])
    assert r.returncode == 0, r.stderr
    script = (out / f"jobqueue-{kind}.sh").read_text()
    assert directive in script and "module load liggghts" in script
    assert "--resources cores=8" in script and "02:00:00" in script and "short" in script
    assert "proj42" in script
    assert "2 runs" in r.stdout and not (out / "runs").exists()   # nothing ran
    # the folder a dry run made (only its job script) takes the next dry run; a user's file there is refused
    again = run_cli(["campaign", "run", p, "-o", out, "--executor", "dask", "--dry-run"])
    assert again.returncode == 0, again.stderr
    (out / "notes.txt").write_text("mine")
    r = run_cli(["campaign", "run", p, "-o", out, "--executor", "dask", "--dry-run"])
    assert r.returncode == 2 and "not a campaign's output" in r.stderr
    assert (out / "notes.txt").read_text() == "mine"
    # ranks_per_run larger than a worker's cores is refused (exit 2)
    bad = write_campaign(p.read_text().replace("ranks_per_run: 4", "ranks_per_run: 9"), name="bad.yaml")
    r = run_cli(["campaign", "run", bad, "-o", tmp_path / "o2", "--executor", "dask", "--dry-run"])
    assert r.returncode == 2 and "ranks_per_run" in r.stderr


@pytest.mark.slow
def test_shipped_paper_campaign_job_script(tmp_path):
    pytest.importorskip("dask_jobqueue")
    from camphelp import ROOT
    r = run_cli(["campaign", "run", ROOT / "campaigns" / "paper.yaml", "-o", tmp_path / "p", "--executor", "dask",
                 "--dry-run"])
    assert r.returncode == 0, r.stderr
    s = (tmp_path / "p" / "jobqueue-slurm.sh").read_text()
    assert "#SBATCH --cpus-per-task=32" in s and "--resources cores=8" in s and "7-00:00:00" in s
    assert "304 runs in 52 cases" in r.stdout
