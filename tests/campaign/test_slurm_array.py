"""``silowf campaign submit --slurm-array``: the sbatch script's content, refusals, and one array task run
locally with $SLURM_ARRAY_TASK_ID set (real LIGGGHTS, a 40-sphere scene, MPI through a launcher template)."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest
from camphelp import BASE_SCENE, cli_env, run_cli

from silowf.campaign import load_campaign
from silowf.campaign.slurm import MARKER, SLURM_DIR, TASK_ENV
from silowf.campaign.store import Store
from silowf.engines.liggghts.runtime import launcher_argv

CAMPAIGN = """\
name: arr
base: scenes/tiny.yaml
set: {grains.count: 40, time.max_discharge_time: 1.0}
repeats: 3
ranks_per_run: RANKS
"""


def _campaign(tmp_path: Path, ranks: int = 1) -> Path:
    (tmp_path / "scenes").mkdir(exist_ok=True)
    (tmp_path / "scenes" / "tiny.yaml").write_text(BASE_SCENE)
    f = tmp_path / "arr.yaml"
    f.write_text(CAMPAIGN.replace("RANKS", str(ranks)))
    return f


def _directives(text: str) -> dict[str, str]:
    out = {}
    for line in text.splitlines():
        if line.startswith("#SBATCH --"):
            k, _, v = line[len("#SBATCH --"):].partition("=")
            out[k] = v
    return out


def test_script_holds_the_array_over_pending_runs_and_the_options(tmp_path):
    f = _campaign(tmp_path)
    r = run_cli(["campaign", "submit", f, "--slurm-array", "--max-parallel", "2", "--partition", "short",
                 "--time", "00:20:00", "--account", "proj-1", "--mpi-launcher", "srun --mpi=pmix", "--print"])
    assert r.returncode == 0, r.stderr
    out = tmp_path / "arr.out"
    script = out / SLURM_DIR / "array.sh"
    text = script.read_text()
    assert r.stdout == text and os.access(script, os.X_OK)
    assert text.splitlines()[:2] == ["#!/bin/bash", MARKER]
    d = _directives(text)
    assert d["array"] == "0-2%2" and d["partition"] == "short" and d["time"] == "00:20:00"
    assert d["account"] == "proj-1" and d["ntasks"] == "1" and d["job-name"] == "silowf-arr"
    assert d["output"] == f"{out / SLURM_DIR}/%A_%a.out"
    assert "export SILOWF_MPI_LAUNCHER='srun --mpi=pmix'" in text
    last = text.splitlines()[-1].split()
    assert last[:4] == ["exec", last[1], "-m", "silowf.campaign.slurm"] and last[4] == str(out)
    runs = Path(last[5]).read_text().split()
    assert runs == [run.run_id for run in load_campaign(f).runs]          # line i = array task i
    assert (out / "scenes" / f"{runs[0]}.json").is_file()                  # the plan the worker reads
    assert "sbatch " + str(script) in r.stderr


@pytest.mark.slow
def test_refusals_write_nothing(tmp_path):
    f = _campaign(tmp_path)
    foreign = tmp_path / "mine.sh"
    foreign.write_text("#!/bin/sh\necho mine\n")
    cases = [
        (["--slurm-array", "--time", "1:00; rm -rf ~"], "--time"),
        (["--slurm-array", "--partition", "a b"], "--partition"),
        (["--slurm-array", "--mpi-launcher", "mpirun $(evil)"], "--mpi-launcher"),
        (["--slurm-array", "--max-parallel", "0"], "--max-parallel"),
        (["--slurm-array", "--script", foreign], "not a script silowf wrote"),
        ([], "--slurm-array"),
    ]
    for args, what in cases:
        r = run_cli(["campaign", "submit", f, *args])
        assert r.returncode == 2, (args, r.stderr)
        assert what in r.stderr and r.stderr.count("\n") == 1, r.stderr
        assert not (tmp_path / "arr.out").exists()
    assert foreign.read_text() == "#!/bin/sh\necho mine\n"


def test_launcher_template_and_root_only_flags():
    mpirun = shutil.which("mpirun.openmpi")
    if mpirun is None:
        pytest.skip("OpenMPI's mpirun.openmpi is not installed")
    assert launcher_argv(3, "mpirun.openmpi -np {np} --bind-to core", as_root=False) == \
        [mpirun, "-np", "3", "--bind-to", "core"]
    assert launcher_argv(3, "mpirun.openmpi -np {np}", as_root=True) == [mpirun, "--allow-run-as-root", "-np", "3"]
    default = launcher_argv(2, "", as_root=False)
    assert "--allow-run-as-root" not in default and default[1:3] == ["-np", "2"]
    assert "--allow-run-as-root" in launcher_argv(2, "", as_root=True)


def test_doctor_names_the_launcher_template_in_use(monkeypatch):
    from silowf.engines.liggghts.runtime import MPI_LAUNCHER_ENV, launcher_in_use, mpi_launcher

    monkeypatch.setenv(MPI_LAUNCHER_ENV, "srun --mpi=pmix")
    assert launcher_in_use() == f"srun --mpi=pmix (${MPI_LAUNCHER_ENV})"
    monkeypatch.delenv(MPI_LAUNCHER_ENV)
    assert launcher_in_use() == mpi_launcher()


def _need_engine():
    if shutil.which("liggghts") is None and not os.environ.get("SILOWF_LIGGGHTS"):
        pytest.skip("LIGGGHTS is not installed")


@pytest.mark.engine
def test_one_array_task_runs_one_run_with_the_real_engine_and_is_resumable(tmp_path):
    _need_engine()
    f = _campaign(tmp_path)
    r = run_cli(["campaign", "submit", f, "--slurm-array", "--max-parallel", "1"])
    assert r.returncode == 0, r.stderr
    out = tmp_path / "arr.out"
    script = out / SLURM_DIR / "array.sh"
    runs = [run.run_id for run in load_campaign(f).runs]
    env = cli_env(**{TASK_ENV: "1"})
    p = subprocess.run(["bash", str(script)], env=env, capture_output=True, text=True, timeout=1800)
    assert p.returncode == 0, p.stdout + p.stderr
    states = Store(out).states(load_campaign(f))
    assert [states[rid].state for rid in runs] == ["pending", "finished", "pending"]
    s = states[runs[1]].summary
    assert s["n_grains_inserted"] == 40 and s["n_grains_discharged"] > 0
    assert (out / "logs" / f"{runs[1]}.log").read_text().count("finished") == 1
    # the same task again: already finished, nothing rerun; a new submission lists only the two left
    again = subprocess.run(["bash", str(script)], env=env, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and "already_finished" in again.stdout
    r2 = run_cli(["campaign", "submit", f, "--slurm-array"])
    assert r2.returncode == 0, r2.stderr
    assert _directives(script.read_text())["array"] == "0-1"
    assert Path(script.read_text().split()[-1]).read_text().split() == [runs[0], runs[2]]
    # an index outside the list is refused by the task
    bad = subprocess.run(["bash", str(script)], env=cli_env(**{TASK_ENV: "7"}), capture_output=True, text=True,
                         timeout=300)
    assert bad.returncode == 2 and "not an index" in bad.stderr


@pytest.mark.slow  # two MPI ranks: about 1 min on an idle 2-core machine, 20 min under a load of 15
@pytest.mark.engine
@pytest.mark.mpi
def test_array_task_starts_the_engine_through_the_launcher_template(tmp_path):
    _need_engine()
    if shutil.which("mpirun") is None:
        pytest.skip("no mpirun")
    f = _campaign(tmp_path, ranks=2)
    # --display-map makes OpenMPI print a "JOB MAP" block: proof that the template reached the engine's launch
    r = run_cli(["campaign", "submit", f, "--slurm-array", "--mpi-launcher", "mpirun -np {np} --display-map"])
    assert r.returncode == 0, r.stderr
    out = tmp_path / "arr.out"
    runs = [run.run_id for run in load_campaign(f).runs]
    p = subprocess.run(["bash", str(out / SLURM_DIR / "array.sh")], env=cli_env(**{TASK_ENV: "0"}),
                       capture_output=True, text=True, timeout=3600)
    assert p.returncode == 0, p.stdout + p.stderr
    s = Store(out).state(runs[0]).summary
    assert s["status"] == "finished" and s["ranks"] == 2
    log = (out / "runs" / runs[0] / "engine.log").read_text()
    assert "JOB MAP" in log and "Num procs: 2" in log
