"""``silowf campaign submit FILE --slurm-array``: one SLURM job array over the campaign's pending runs.

No Dask, no server: ``sbatch`` starts array task ``i``, which runs line ``i`` of a run list with the same
worker command as the local and Dask executors (:func:`silowf.campaign.executors.run_job_task`: the run's
lock, the resume and failure rules, ``logs/<run_id>.log``). Written into OUT_ROOT (silowf's own folder)::

    OUT_ROOT/slurm/runs-<digest>.txt   the array's run ids, one per line (named by their content)
    OUT_ROOT/slurm/array.sh            the sbatch script (or --script PATH: a new file, or one this wrote)
    OUT_ROOT/slurm/<job>_<task>.out    each array task's output (SLURM's --output)

A task whose run is already finished, or held by another process, exits 0 without running it; submitting
again after a partial array (time limit, node failure) lists only the runs still to do. ``campaign
status`` and ``campaign report`` rebuild ``summary.csv`` from disk afterwards.

``python -m silowf.campaign.slurm OUT_ROOT RUN_LIST`` is what a task runs (``$SLURM_ARRAY_TASK_ID`` picks
the line); it can be run by hand with that variable set.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import re
import shlex
import signal
import sys
from dataclasses import dataclass
from pathlib import Path

from .. import __version__, atomic
from ..engines.liggghts.runtime import MPI_LAUNCHER_ENV, parse_launcher
from ..errors import InputError
from .schema import BATCH_NAME, BATCH_PATH, WALLTIME
from .spec import Campaign, RunSpec
from .store import Store

SLURM_DIR = "slurm"
SCRIPT_NAME = "array.sh"
#: The first comment line of every script this module writes: only such a file may be replaced.
MARKER = "# silowf campaign submit --slurm-array"
TASK_ENV = "SLURM_ARRAY_TASK_ID"
#: SLURM's default MaxArraySize is 1001 (indices 0–1000); a larger array is refused by sbatch.
MAX_ARRAY = 1001


@dataclass(frozen=True)
class ArrayOptions:
    """The sbatch settings of the array (None: SLURM's default, or the campaign's ``cluster:`` value)."""

    max_parallel: int | None = None     # tasks running at once (--array=…%M)
    partition: str | None = None
    time: str | None = None             # per task, HH:MM:SS or D-HH:MM:SS
    account: str | None = None
    mpi_launcher: str | None = None     # exported as $SILOWF_MPI_LAUNCHER, e.g. "srun" or "mpirun -np {np}"
    python: str | None = None           # python on the compute nodes (default: this one)
    retry_failed: bool = False


@dataclass(frozen=True)
class Submission:
    script: Path
    run_list: Path
    runs: list[str]
    text: str


def checked_options(o: ArrayOptions) -> ArrayOptions:
    """``o``, or InputError naming the option whose value is not allowed."""
    if o.max_parallel is not None and not 1 <= o.max_parallel <= 4096:
        raise InputError(f"--max-parallel: must be within 1–4096 (got {o.max_parallel})")
    for flag, value, token in (("--partition", o.partition, BATCH_NAME), ("--account", o.account, BATCH_NAME),
                               ("--time", o.time, WALLTIME), ("--python", o.python, BATCH_PATH)):
        if value is not None:
            try:
                token.check(value)
            except ValueError as e:
                raise InputError(f"{flag}: {e}") from None
    if o.mpi_launcher is not None:
        parse_launcher(o.mpi_launcher, "--mpi-launcher")
    return o


def todo_runs(campaign: Campaign, store: Store, retry_failed: bool) -> list[RunSpec]:
    """The runs an array should run: neither finished, nor running elsewhere, nor failed (unless retried)."""
    states = store.states(campaign) if store.root.is_dir() else {}
    out = []
    for r in campaign.runs:
        st = states.get(r.run_id)
        state = st.state if st else "pending"
        if state in ("finished", "running") or (state == "failed" and not retry_failed):
            continue
        out.append(r)
    return out


def script_text(campaign: Campaign, store: Store, run_list: Path, n: int, o: ArrayOptions) -> str:
    """The sbatch script of an array of ``n`` tasks over ``run_list``."""
    cl = campaign.cluster
    partition = o.partition or (cl.queue if cl else None)
    account = o.account or (cl.account if cl else None)
    walltime = o.time or (cl.walltime if cl else None)
    python = o.python or (cl.python if cl and cl.python else sys.executable)
    array = f"0-{n - 1}" + (f"%{o.max_parallel}" if o.max_parallel else "")
    out = store.root / SLURM_DIR
    lines = ["#!/bin/bash", MARKER,
             f"# silowf {__version__}: campaign {campaign.name}, {n} run(s) of {store.root}; submit with sbatch",
             f"#SBATCH --job-name=silowf-{re.sub(r'[^A-Za-z0-9_.+-]', '_', campaign.name)[:100]}",
             f"#SBATCH --array={array}",
             f"#SBATCH --ntasks={campaign.ranks_per_run}",
             f"#SBATCH --output={out}/%A_%a.out"]
    lines += [f"#SBATCH --{k}={v}" for k, v in (("partition", partition), ("account", account),
                                                   ("time", walltime)) if v]
    lines += [f"#SBATCH {d}" for d in (cl.job_extra_directives if cl else [])]
    lines += ["set -eu"]
    lines += list(cl.job_script_prologue) if cl else []
    if o.mpi_launcher:
        lines.append(f"export {MPI_LAUNCHER_ENV}={shlex.quote(o.mpi_launcher)}")
    argv = [python, "-m", "silowf.campaign.slurm", str(store.root), str(run_list)]
    argv += ["--retry-failed"] if o.retry_failed else []
    lines.append("exec " + " ".join(shlex.quote(a) for a in argv))
    return "\n".join(lines) + "\n"


def _check_script_path(path: Path, default: bool) -> None:
    """Refuse a script path that exists and is not a script this module wrote (or whose folder is missing)."""
    if not os.path.lexists(path):
        if not default and not path.parent.is_dir():
            raise InputError(f"--script {path}: {path.parent} is not a directory")
        return
    if path.is_symlink() or not path.is_file():
        raise InputError(f"--script {path}: exists and is not a regular file; choose another path")
    try:
        with open(path, "rb") as f:
            head = f.read(256).decode("utf-8", "replace").splitlines()
    except OSError as e:
        raise InputError(f"--script {path}: cannot be read ({e.strerror})") from None
    if len(head) < 2 or head[1] != MARKER:
        raise InputError(f"--script {path}: exists and is not a script silowf wrote; choose another path "
                         "(nothing was written)")


def write_submission(campaign: Campaign, store: Store, o: ArrayOptions, script: Path | None = None,
                     sweeps: list[str] | None = None) -> Submission:
    """Write the plan, the run list and the sbatch script for the runs still to do (of ``sweeps`` only, if
    given); InputError before anything is written if an option, the script path or OUT_ROOT is refused."""
    checked_options(o)
    store.check_usable()
    for what, path in (("OUT_ROOT", str(store.root)), ("python", o.python or sys.executable)):
        try:
            BATCH_PATH.check(path)
        except ValueError as e:
            raise InputError(f"campaign submit: the {what} path cannot go into an sbatch script: {e}") from None
    default = script is None
    script = store.root / SLURM_DIR / SCRIPT_NAME if default else Path(script).absolute()
    _check_script_path(script, default)
    todo = campaign.select_sweeps(sweeps) if sweeps else campaign
    runs = [r.run_id for r in todo_runs(todo, store, o.retry_failed)]
    if not runs:
        raise InputError(f"campaign {campaign.name}: no run to submit (all {len(todo.runs)} finished, running "
                         "or failed; --retry-failed also submits the failed ones)")
    if len(runs) > MAX_ARRAY:
        raise InputError(f"campaign {campaign.name}: {len(runs)} runs to do, more than SLURM's default "
                         f"MaxArraySize ({MAX_ARRAY}); submit a part with --sweep NAME, or use --executor dask")
    store.write_plan(campaign, campaign.executor.run_limits())
    digest = hashlib.sha256("\n".join(runs).encode()).hexdigest()[:12]
    run_list = store.root / SLURM_DIR / f"runs-{digest}.txt"
    run_list.parent.mkdir(parents=True, exist_ok=True)
    atomic.write_text(run_list, "\n".join(runs) + "\n")
    text = script_text(campaign, store, run_list, len(runs), o)
    atomic.write_text(script, text)
    script.chmod(0o755)
    return Submission(script, run_list, runs, text)


# ---------------------------------------------------------------------------------------------------
# One array task


def _on_term(signum, frame):  # scancel / the time limit: unwind, so the worker is stopped and the run marked
    signal.signal(signum, signal.SIG_IGN)
    raise KeyboardInterrupt(f"array task stopped by signal {signum}")


def task_main(argv: list[str] | None = None) -> int:
    """Run the run on line ``$SLURM_ARRAY_TASK_ID`` of RUN_LIST; exit 0 if it finished (now or before) or is
    held by another process, else the worker's status (1 failed, 4 interrupted, 2 bad input)."""
    from .executors import WorkerCommand, run_job_task
    from .worker import OutcomeKind

    p = argparse.ArgumentParser(prog="python -m silowf.campaign.slurm")
    p.add_argument("out_root")
    p.add_argument("run_list")
    p.add_argument("--retry-failed", action="store_true")
    a = p.parse_args(argv)
    index = os.environ.get(TASK_ENV, "")
    runs = Path(a.run_list).read_text().split()
    if not index.isdigit() or int(index) >= len(runs):
        print(f"silowf array task: ${TASK_ENV}={index!r} is not an index of {a.run_list} (0–{len(runs) - 1})",
              file=sys.stderr)
        return 2
    run_id = runs[int(index)]
    signal.signal(signal.SIGTERM, _on_term)
    print(f"silowf array task {index}: run {run_id} (log: {Store(a.out_root).log_file(run_id)})", flush=True)
    try:
        o = run_job_task(WorkerCommand(a.out_root, a.retry_failed), run_id)
    except KeyboardInterrupt as e:
        print(f"silowf array task {index}: run {run_id} interrupted ({e}); submit again to redo it", flush=True)
        return 4
    print(f"silowf array task {index}: run {run_id} {o.outcome.value}" + (f": {o.error}" if o.error else ""),
          flush=True)
    if o.outcome in (OutcomeKind.FINISHED, OutcomeKind.ALREADY_FINISHED, OutcomeKind.BUSY):
        return 0
    return 1 if o.outcome in (OutcomeKind.FAILED, OutcomeKind.SKIPPED_FAILED) else 4


if __name__ == "__main__":
    sys.exit(task_main())
