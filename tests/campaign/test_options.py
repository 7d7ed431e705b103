"""The typed options of a campaign run: the runner a worker imports (RunnerRef, text only at the process
boundary), the executor kind and the options' refusals (exit 2 naming the flag, nothing written)."""

from __future__ import annotations

import pytest

from silowf.campaign import CampaignOptions, ExecutorKind, RunnerRef, run_campaign
from silowf.campaign.options import RUN_SCENE
from silowf.errors import InputError
from silowf.runner import run_scene

from camphelp import FAKE, FAKE_OPTIONS
from refusal import assert_refused


def test_a_runner_crosses_the_process_boundary_as_module_function():
    import fakerun

    ref = RunnerRef.from_arg(FAKE)
    assert (ref.module, ref.function) == ("fakerun", "run_one") and ref.to_arg() == FAKE
    assert ref == RunnerRef.of(fakerun.run_one) and ref.load() is fakerun.run_one
    assert RunnerRef.of(run_scene) == RUN_SCENE and RUN_SCENE.load() is run_scene


@pytest.mark.bad_input
@pytest.mark.parametrize("text", ["fakerun", ":run_one", "fakerun:", "fake run:run_one", "fakerun:1st", "a..b:f"])
def test_a_runner_that_is_not_module_function_is_refused(text):
    with pytest.raises(InputError, match="--runner: give module:function") as err:
        RunnerRef.from_arg(text)
    assert err.value.exit_status == 2


@pytest.mark.bad_input
def test_campaign_run_refuses_a_bad_runner_before_anything_runs(camp_dir, tmp_path, capsys):
    (camp_dir / "c.yaml").write_text("base: scenes/tiny.yaml\n")
    assert_refused(["campaign", "run", camp_dir / "c.yaml", "-o", tmp_path / "out", "--runner", "fakerun"],
                   "--runner: give module:function", capsys, watch=[tmp_path])


@pytest.mark.bad_input
def test_a_scheduler_needs_the_dask_executor(camp_dir, tmp_path, capsys):
    (camp_dir / "c.yaml").write_text("base: scenes/tiny.yaml\n")
    for flags in ((), ("--dry-run",)):
        assert_refused(["campaign", "run", camp_dir / "c.yaml", "-o", tmp_path / "out", "--scheduler", "tcp://h:8786",
                        *flags], "--scheduler: only with --executor dask", capsys, watch=[tmp_path])
    with pytest.raises(InputError, match="--scheduler: only with --executor dask"):
        CampaignOptions(scheduler="tcp://h:8786").executor_kind("local")


def test_the_executor_kind_the_options_choose():
    opts = CampaignOptions()
    assert opts.executor_kind("local") is ExecutorKind.LOCAL and opts.executor_kind("dask") is ExecutorKind.DASK
    assert opts.executor_kind("local", client=object()) is ExecutorKind.DASK     # a client means Dask
    assert CampaignOptions(executor=ExecutorKind.LOCAL).executor_kind("dask") is ExecutorKind.LOCAL
    assert CampaignOptions(executor="dask", scheduler="tcp://h:8786").executor_kind("local") is ExecutorKind.DASK


def test_options_are_frozen_values():
    assert FAKE_OPTIONS.extra_path and isinstance(FAKE_OPTIONS.extra_path, tuple)
    assert CampaignOptions(sweeps=["a", "b"]).sweeps == ("a", "b")
    with pytest.raises(AttributeError):
        FAKE_OPTIONS.retry_failed = True  # type: ignore[misc]
    with pytest.raises(TypeError, match="runner: a RunnerRef"):
        CampaignOptions(runner=FAKE)  # type: ignore[arg-type]


def test_an_unknown_option_keyword_is_refused_before_anything_is_written(write_campaign, tmp_path):
    c = write_campaign("base: scenes/tiny.yaml\n")
    with pytest.raises(TypeError, match="unexpected keyword argument 'retry'"):
        run_campaign(c, tmp_path / "out", FAKE_OPTIONS, retry=True)
    assert not (tmp_path / "out").exists()


def _launcher_seen(camp_dir, tmp_path, executor: str) -> set[str | None]:
    """Run a two-run campaign with the fake runner and ``executor`` (YAML); the launchers its runs saw."""
    from fakerun import LAUNCHER_SEEN

    from silowf.campaign import load_campaign

    (camp_dir / "c.yaml").write_text("base: scenes/tiny.yaml\nrepeats: 2\n" + executor)
    out = tmp_path / "out"
    assert run_campaign(load_campaign(camp_dir / "c.yaml"), out, FAKE_OPTIONS).ok
    return {(d / LAUNCHER_SEEN).read_text() if (d / LAUNCHER_SEEN).exists() else None
            for d in (out / "runs").iterdir()}


def test_the_campaign_file_names_the_mpi_launcher_of_its_runs(camp_dir, tmp_path, monkeypatch):
    monkeypatch.delenv("SILOWF_MPI_LAUNCHER", raising=False)
    monkeypatch.setenv("FAKE_RUN_SLEEP", "0.01")
    assert _launcher_seen(camp_dir, tmp_path / "a", "") == {None}
    seen = _launcher_seen(camp_dir, tmp_path / "b", "executor: {mpi_launcher: 'srun --mpi=pmix'}\n")
    assert seen == {"srun --mpi=pmix"}
    # the environment where the worker runs (or `campaign submit --mpi-launcher`, which exports it) wins
    monkeypatch.setenv("SILOWF_MPI_LAUNCHER", "mpirun -np {np}")
    assert _launcher_seen(camp_dir, tmp_path / "c", "executor: {mpi_launcher: srun}\n") == {"mpirun -np {np}"}


@pytest.mark.bad_input
@pytest.mark.parametrize("launcher", ["''", "'srun; rm -rf x'", "'mpirun $(id)'"])
def test_a_launcher_that_is_not_a_command_is_refused(camp_dir, tmp_path, capsys, launcher):
    (camp_dir / "c.yaml").write_text(f"base: scenes/tiny.yaml\nexecutor: {{mpi_launcher: {launcher}}}\n")
    assert_refused(["campaign", "run", camp_dir / "c.yaml", "-o", tmp_path / "out", "--runner", FAKE],
                   "executor.mpi_launcher", capsys, watch=[tmp_path])
