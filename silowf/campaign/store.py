"""A campaign's output folder (OUT_ROOT): run directories, per-run locks, state decided from disk.

Layout::

    OUT_ROOT/
      .lock                 short exclusive lock around writes of the files below (several campaign processes)
      campaign.json         the expanded plan: every run's id, case, repeat, seed and swept values
      scenes/<run_id>.json  the scene (canonical, all defaults filled in) a worker runs, plus run options
      runs/<run_id>/        the run directory (silowf.runner); <run_id> is the scene hash, nothing else
      locks/<run_id>.lock   held (fcntl.flock) by the process running that run, for as long as it runs
      logs/<run_id>.log     the worker's output
      summary.csv, summary.parquet, figures/

Only hexadecimal run ids become paths, so nothing in a campaign file can name a path outside OUT_ROOT.
A run's state is read from disk every time (nothing is cached between invocations):

- ``finished``: :func:`silowf.rundir.is_finished` and every output the run's ``measure`` promises is there
  (:data:`silowf.rundir.RUN_OUTPUTS`, :meth:`Store.missing_outputs`) — skipped;
- ``failed``: the run's summary says so — reported; redone only with ``--retry-failed``;
- ``interrupted``: its summary says so, or it says ``running`` but no process holds its lock (the process
  died, e.g. ``kill -9``), or it says finished with outputs missing (deleted by hand, say) — redone from
  scratch;
- ``running``: a live process holds its lock (possibly another campaign process) — left alone;
- ``pending``: no run directory yet.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import re
import socket
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

from .. import atomic
from ..errors import InputError
from ..rundir import RUN_OUTPUTS, RunStatus, empty_for_redo, is_finished, missing_outputs, read_summary
from ..scene import MEASUREMENTS
from .spec import Campaign, RunSpec

STATES = ("finished", "running", "failed", "interrupted", "pending")
_ID = re.compile(r"^[0-9a-f]{16}$")
PLAN = "campaign.json"
#: the batch script ``campaign run --dry-run`` writes for a cluster section (``kind``: slurm or pbs)
JOB_SCRIPT = "jobqueue-{kind}.sh"
JOB_SCRIPT_KINDS = ("slurm", "pbs")


def _check_id(run_id: str) -> str:
    if not _ID.match(run_id):
        raise InputError(f"not a run id: {run_id!r} (16 hexadecimal digits)")
    return run_id


@dataclass
class RunState:
    run_id: str
    state: str                       # one of STATES
    summary: dict[str, Any] | None
    error: str | None = None
    holder: str | None = None        # "pid@host" of the process running it


class RunLock:
    """An exclusive, non-blocking flock on ``locks/<run_id>.lock``; released when closed or on process death."""

    def __init__(self, path: Path):
        self.path = path
        self.fd: int | None = None

    def acquire(self) -> bool:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            os.close(fd)
            if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                return False
            raise InputError(f"{self.path}: file locks (flock) do not work on this file system ({e.strerror}); "
                             "put the campaign output on a file system that supports them") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}@{socket.gethostname()}\n".encode())
        self.fd = fd
        return True

    def release(self) -> None:
        if self.fd is not None:
            fd, self.fd = self.fd, None
            try:
                fcntl.flock(fd, fcntl.LOCK_UN)
            finally:
                os.close(fd)

    def __enter__(self) -> "RunLock":
        return self

    def __exit__(self, *exc) -> None:
        self.release()


class Store:
    """One OUT_ROOT."""

    def __init__(self, root: str | Path):
        self.root = Path(root).absolute()

    # paths -----------------------------------------------------------------------------------------
    def run_dir(self, run_id: str) -> Path:
        return self.root / "runs" / _check_id(run_id)

    def scene_file(self, run_id: str) -> Path:
        return self.root / "scenes" / f"{_check_id(run_id)}.json"

    def measure(self, run_id: str) -> list[str]:
        """The run's ``measure`` from its scene file (every measurement when that cannot be read)."""
        try:
            m = json.loads(self.scene_file(run_id).read_text())["scene"]["measure"]
        except (OSError, ValueError, KeyError, TypeError):
            return list(MEASUREMENTS)
        return [x for x in m if x in RUN_OUTPUTS] if isinstance(m, list) else list(MEASUREMENTS)

    def missing_outputs(self, run_id: str) -> list[str]:
        """Outputs the run's ``measure`` promises that its directory lacks."""
        return missing_outputs(self.run_dir(run_id), self.measure(run_id))

    def lock_file(self, run_id: str) -> Path:
        return self.root / "locks" / f"{_check_id(run_id)}.lock"

    def log_file(self, run_id: str) -> Path:
        return self.root / "logs" / f"{_check_id(run_id)}.log"

    # creation --------------------------------------------------------------------------------------
    def check_usable(self) -> None:
        """Refuse an OUT_ROOT that exists and holds something other than a campaign's output."""
        r = self.root
        if r.exists() and not r.is_dir():
            raise InputError(f"-o {r}: exists and is not a directory")
        own = {JOB_SCRIPT.format(kind=k) for k in JOB_SCRIPT_KINDS}  # what a dry run alone leaves
        if r.is_dir() and any(p.name not in own for p in r.iterdir()) and not ((r / PLAN).exists()
                                                                             or (r / "runs").is_dir()):
            raise InputError(f"-o {r}: the folder is not empty and is not a campaign's output; choose another")

    @contextlib.contextmanager
    def root_lock(self) -> Iterator[None]:
        """Blocking exclusive lock on OUT_ROOT/.lock, for short read-modify-write sections."""
        self.root.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.root / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX)
            except OSError as e:
                raise InputError(f"{self.root / '.lock'}: file locks (flock) do not work here ({e.strerror})") \
                    from None
            yield
        finally:
            os.close(fd)

    def write_plan(self, campaign: Campaign, options: dict[str, Any]) -> None:
        """campaign.json and one scenes/<id>.json per run (atomic; identical content is harmless to rewrite)."""
        self.check_usable()
        with self.root_lock():
            for d in ("runs", "scenes", "locks", "logs"):
                (self.root / d).mkdir(parents=True, exist_ok=True)
            for r in campaign.runs:
                job = {"run_id": r.run_id, "scene": r.scene_data(), "ranks": r.ranks,
                       "wall_time_limit_s": options.get("wall_time_limit_s"),
                       "hang_timeout_s": options.get("hang_timeout_s", 600.0)}
                if options.get("mpi_launcher") is not None:  # only when named: older job files stay the same
                    job["mpi_launcher"] = options["mpi_launcher"]
                path = self.scene_file(r.run_id)
                text = json.dumps(job, indent=1, sort_keys=True) + "\n"
                if not path.exists() or path.read_text() != text:
                    atomic.write_text(path, text)
            plan = {"campaign": campaign.name,
                    "file": str(campaign.path.resolve()) if campaign.path else None,
                    "written_unix": time.time(), "param_keys": campaign.param_keys,
                    "runs": [plan_entry(r) for r in campaign.runs]}
            atomic.write_json(self.root / PLAN, plan)

    # state -----------------------------------------------------------------------------------------
    def lock(self, run_id: str) -> RunLock:
        return RunLock(self.lock_file(run_id))

    def is_locked(self, run_id: str) -> bool:
        path = self.lock_file(run_id)
        if not path.exists():
            return False
        lk = RunLock(path)
        if lk.acquire():
            lk.release()
            return False
        return True

    def holder(self, run_id: str) -> str | None:
        try:
            return self.lock_file(run_id).read_text().strip() or None
        except OSError:
            return None

    def state(self, run_id: str, check_lock: bool = True) -> RunState:
        d = self.run_dir(run_id)
        locked = check_lock and self.is_locked(run_id)
        s = read_summary(d)
        if locked:
            return RunState(run_id, "running", s, holder=self.holder(run_id))
        if s is None:
            if d.exists() and any(d.iterdir()):
                return RunState(run_id, "interrupted", None, error="run directory without a summary")
            return RunState(run_id, "pending", None)
        status = s.get("status")
        if status == RunStatus.FINISHED.value:
            missing = self.missing_outputs(run_id)
            if is_finished(d, self.measure(run_id)) and not missing:
                return RunState(run_id, "finished", s)
            return RunState(run_id, "interrupted", s, error="summary says finished but outputs are missing"
                            + (f" ({', '.join(missing)})" if missing else ""))
        if status == RunStatus.FAILED.value:
            return RunState(run_id, "failed", s, error=s.get("error"))
        if status == RunStatus.RUNNING.value:
            return RunState(run_id, "interrupted", s, error="the process running it died")
        return RunState(run_id, "interrupted", s, error=s.get("error"))

    def states(self, campaign: Campaign) -> dict[str, RunState]:
        return {r.run_id: self.state(r.run_id) for r in campaign.runs}

    def clear_run(self, run_id: str) -> None:
        """Empty a run directory before redoing it: only silowf's own files go (:func:`silowf.rundir.empty_for_redo`)."""
        d = self.run_dir(run_id)
        if not os.path.lexists(d):
            return
        if d.is_symlink() or not d.is_dir():
            raise InputError(f"{d}: not a run directory; remove it by hand")
        empty_for_redo(d)

    def stale_run_dirs(self, campaign: Campaign) -> list[str]:
        ids = set(campaign.by_id()) | {r.run_id for r in campaign.reserve}  # an adaptive seed not (yet) planned
        runs = self.root / "runs"
        if not runs.is_dir():
            return []
        return sorted(p.name for p in runs.iterdir() if p.is_dir() and p.name not in ids)


def plan_entry(r: RunSpec) -> dict[str, Any]:
    return {"run_id": r.run_id, "case_id": r.case_id, "case_index": r.case_index, "repeat": r.repeat,
            "seed": r.seed, "label": r.label, "params": r.params, "ranks": r.ranks, **r.derived}
