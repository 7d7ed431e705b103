"""Run one campaign run in this process: ``python -m silowf.campaign.worker OUT_ROOT RUN_ID``.

Both executors start this same command (the local one directly, the Dask one from inside a task), so the
lock, resume and failure rules live here once:

1. take the run's lock (non-blocking); if another process holds it, exit BUSY;
2. decide from disk: finished → exit ALREADY_FINISHED; failed and no ``--retry-failed`` → SKIPPED_FAILED;
   anything else (interrupted, dead, partial) → delete the run directory and run from scratch;
3. run ``silowf.runner.run_scene`` (or the ``--runner module:function`` given: a test's or a study's
   :class:`~silowf.campaign.options.RunnerRef`) into
   ``OUT_ROOT/runs/<run_id>``; exit 0 if it finished, else the error's exit status.

If the process that started this one dies (the campaign was killed, even with SIGKILL), this worker sends
itself SIGTERM: the runner then stops the engine's process group and marks the run interrupted, so no
engine is left running on its own.
"""

from __future__ import annotations

import argparse
import enum
import json
import os
import signal
import sys
import threading
import time
import traceback
from pathlib import Path

from .options import RUN_SCENE, RunnerRef


class OutcomeKind(str, enum.Enum):
    """What became of one run a campaign started (the worker's exit status, or the run directory, says)."""

    FINISHED = "finished"
    ALREADY_FINISHED = "already_finished"
    BUSY = "busy"                      # another process holds the run's lock
    SKIPPED_FAILED = "skipped_failed"  # failed before, and failed runs are not redone
    FAILED = "failed"
    INTERRUPTED = "interrupted"


OK = 0
ALREADY_FINISHED = 20
BUSY = 21
SKIPPED_FAILED = 22
#: The worker's own exit statuses; any other is the run's error's (:mod:`silowf.errors`) or a signal's.
OUTCOMES = {OK: OutcomeKind.FINISHED, ALREADY_FINISHED: OutcomeKind.ALREADY_FINISHED, BUSY: OutcomeKind.BUSY,
            SKIPPED_FAILED: OutcomeKind.SKIPPED_FAILED}


def _watch_parent(ppid: int) -> None:
    while True:
        time.sleep(0.5)
        if os.getppid() != ppid:
            os.kill(os.getpid(), signal.SIGTERM)
            return


def _on_term(signum, frame):  # outside the engine's own handler: unwind as an interruption
    # once only: a later SIGTERM (the parent watch after the campaign's own stop) must not interrupt the
    # recording of this one; a worker that then lingers is SIGKILLed by the campaign after its grace time
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise KeyboardInterrupt(f"stopped by signal {signum} (campaign stopped or its process died)")


def run_job(out_root: str | Path, run_id: str, retry_failed: bool = False, runner: RunnerRef = RUN_SCENE) -> int:
    from .. import atomic
    from ..errors import SilowfError
    from ..scene import scene_from_dict, scene_hash
    from ..rundir import SUMMARY, SUMMARY_SCHEMA_VERSION, RunStatus, read_summary
    from .store import Store

    store = Store(out_root)
    lock = store.lock(run_id)
    if not lock.acquire():
        return BUSY
    try:
        st = store.state(run_id, check_lock=False)
        if st.state == "finished":
            return ALREADY_FINISHED
        if st.state == "failed" and not retry_failed:
            return SKIPPED_FAILED
        job = json.loads(store.scene_file(run_id).read_text())
        scene = scene_from_dict(job["scene"], source=str(store.scene_file(run_id)))
        if scene_hash(scene) != run_id:
            raise SystemExit(f"{store.scene_file(run_id)}: the scene's hash is {scene_hash(scene)}, not {run_id} "
                             "(edited by hand, or a different silowf version?)")
        store.clear_run(run_id)
        run_dir = store.run_dir(run_id)
        run_one = runner.load()
        if job.get("mpi_launcher"):  # the campaign's executor.mpi_launcher, unless this host's environment names one
            from ..engines.liggghts.runtime import MPI_LAUNCHER_ENV

            os.environ.setdefault(MPI_LAUNCHER_ENV, job["mpi_launcher"])
        print(f"silowf campaign worker: run {run_id} ({scene.name}) pid {os.getpid()}", flush=True)
        t0 = time.time()
        try:
            run_one(scene, run_dir, ranks=int(job.get("ranks", 1)), overwrite=True,
                    wall_time_limit_s=job.get("wall_time_limit_s"), hang_timeout_s=job.get("hang_timeout_s"),
                    show_progress=False)
            print(f"silowf campaign worker: run {run_id} finished in {time.time() - t0:.1f} s", flush=True)
            return OK
        except BaseException as e:  # noqa: BLE001 - every failure is recorded in the run's summary
            status = getattr(e, "exit_status", 4 if isinstance(e, KeyboardInterrupt) else 1)
            msg = str(e) if isinstance(e, SilowfError) else f"{type(e).__name__}: {e}"
            print(f"silowf campaign worker: run {run_id} stopped: {msg}", flush=True)
            if not isinstance(e, (SilowfError, KeyboardInterrupt)):
                traceback.print_exc()
            s = read_summary(run_dir)
            if s is None or s.get("status") in (None, RunStatus.RUNNING.value):
                # the runner stopped before (or without) recording the failure: record it here
                state = RunStatus.INTERRUPTED if isinstance(e, KeyboardInterrupt) else RunStatus.FAILED
                base = s or {"scene_name": scene.name, "scene_hash": run_id, "started_unix": t0,
                             "schema_version": SUMMARY_SCHEMA_VERSION}
                base.update(status=state.value, error=msg)
                atomic.write_json(run_dir / SUMMARY, base)
            return status
    finally:
        lock.release()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m silowf.campaign.worker")
    p.add_argument("out_root")
    p.add_argument("run_id")
    p.add_argument("--retry-failed", action="store_true")
    p.add_argument("--runner", default=None)
    p.add_argument("--parent-pid", type=int, default=None)
    a = p.parse_args(argv)
    ppid = a.parent_pid or os.getppid()
    if os.getppid() != ppid:
        return 4
    threading.Thread(target=_watch_parent, args=(ppid,), daemon=True).start()
    signal.signal(signal.SIGTERM, _on_term)
    try:
        runner = RunnerRef.from_arg(a.runner) if a.runner else RUN_SCENE
        return run_job(a.out_root, a.run_id, a.retry_failed, runner)
    except KeyboardInterrupt:
        return 4


if __name__ == "__main__":
    sys.exit(main())
