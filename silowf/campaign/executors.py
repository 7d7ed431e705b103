"""Executing a campaign: the local executor (subprocesses on this machine) and the Dask one.

Both start the same worker command per run (:mod:`silowf.campaign.worker`) — the local executor as a
child process, the Dask executor from inside a task on a Dask worker — and both are driven by
:func:`drive`, which decides from disk what to run, re-queues runs held by another process until that one
lets go, shows progress and keeps ``summary.csv`` up to date.

Local: as many runs at once as cores (``os.cpu_count()``), a run of ``ranks_per_run`` MPI ranks counting
that many cores; ``max_parallel`` caps the number of runs. Dask: runs go to the scheduler; when the
workers declare a ``cores`` resource (silowf's LocalCluster and jobqueue clusters do), each run asks for
``ranks_per_run`` of it.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Protocol, Sequence, TextIO

from ..errors import InputError, RunInterrupted
from . import worker as W
from .options import RUN_SCENE, CampaignOptions, RunnerRef
from .spec import Campaign, ClusterSpec, RunSpec
from .store import Store
from .worker import OutcomeKind


@dataclass(frozen=True)
class Outcome:
    run_id: str
    outcome: OutcomeKind
    returncode: int | None
    error: str | None = None
    wall_s: float = 0.0


@dataclass(frozen=True)
class WorkerCommand:
    """The worker command (:mod:`silowf.campaign.worker`) every run of a campaign is started with, but for the
    run id: the campaign's OUT_ROOT, whether failed runs are redone, the runner, and the folders prepended to
    the worker's PYTHONPATH."""

    out_root: str
    retry_failed: bool = False
    runner: RunnerRef = RUN_SCENE
    extra_path: tuple[str, ...] = ()

    @classmethod
    def of(cls, store: Store, options: CampaignOptions) -> "WorkerCommand":
        return cls(str(store.root), options.retry_failed, options.runner, tuple(options.extra_path))

    def argv(self, run_id: str, parent_pid: int) -> list[str]:
        argv = [sys.executable, "-m", "silowf.campaign.worker", self.out_root, run_id, "--parent-pid", str(parent_pid)]
        if self.retry_failed:
            argv.append("--retry-failed")
        if self.runner != RUN_SCENE:
            argv += ["--runner", self.runner.to_arg()]
        return argv

    def env(self) -> dict[str, str]:
        """This process's environment; PYTHONPATH: ``extra_path``, then this silowf's checkout (the worker must
        import the same silowf as this process, also a checkout run without installing), then the rest."""
        env = dict(os.environ)
        here = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = os.pathsep.join([*self.extra_path, here, *filter(None, [env.get("PYTHONPATH")])])
        return env

    def start(self, run_id: str, log: Any) -> subprocess.Popen:
        """The worker of ``run_id``, its output into the open file ``log``, in a session of its own."""
        return subprocess.Popen(self.argv(run_id, os.getpid()), stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, env=self.env(), start_new_session=True)


def classify(store: Store, run_id: str, returncode: int | None, wall_s: float = 0.0) -> Outcome:
    """What a worker's exit status (and the run directory) says happened."""
    if returncode in W.OUTCOMES:
        st = store.state(run_id, check_lock=False) if returncode == W.SKIPPED_FAILED else None
        return Outcome(run_id, W.OUTCOMES[returncode], returncode, st.error if st else None, wall_s)
    st = store.state(run_id, check_lock=False)
    if st.state == "failed":
        return Outcome(run_id, OutcomeKind.FAILED, returncode, st.error, wall_s)
    if st.state == "finished":  # a runner that finished but exited non-zero afterwards
        return Outcome(run_id, OutcomeKind.FINISHED, returncode, None, wall_s)
    why = st.error if st.summary and st.summary.get("status") != "running" else None
    if why is None:
        why = (f"worker killed by signal {-returncode}" if returncode is not None and returncode < 0
               else f"worker exited with status {returncode} before the run recorded an outcome; see "
                    f"{store.log_file(run_id)}")
    kind = OutcomeKind.INTERRUPTED if st.state == "interrupted" else OutcomeKind.FAILED
    return Outcome(run_id, kind, returncode, why, wall_s)


def run_job_task(command: WorkerCommand, run_id: str) -> Outcome:
    """What a Dask task (and a SLURM array task) does: start the worker command, wait, report. Runs on the
    host that runs the run."""
    store = Store(command.out_root)
    log = store.log_file(run_id)
    log.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    with open(log, "ab") as f:
        proc = command.start(run_id, f)
        try:
            rc = proc.wait()
        except BaseException:
            _stop(proc)
            raise
    return classify(store, run_id, rc, time.monotonic() - t0)


def _stop(proc: subprocess.Popen, grace_s: float = 20.0, signalled: bool = False) -> None:
    """SIGTERM the worker (it stops its engine and marks the run interrupted), SIGKILL if it lingers.

    ``signalled``: the SIGTERM was already sent — only wait. A second SIGTERM would interrupt the worker
    while it records the first as an interruption."""
    if proc.poll() is not None:
        return
    try:
        if not signalled:
            proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=grace_s)
    except subprocess.TimeoutExpired:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()
    except ProcessLookupError:
        pass


class Executor(Protocol):
    def can_start(self, run: RunSpec) -> bool: ...
    def start(self, run: RunSpec) -> None: ...
    def poll(self) -> list[Outcome]: ...
    def running(self) -> int: ...
    def slots(self) -> int: ...
    def stop_all(self) -> None: ...
    def close(self) -> None: ...


class LocalExecutor:
    """Each run in its own worker process, at most ``cores`` cores' worth of ranks at once."""

    def __init__(self, store: Store, options: CampaignOptions):
        self.store = store
        self.command = WorkerCommand.of(store, options)
        self.cores = options.cores or os.cpu_count() or 1
        self.max_parallel = options.max_parallel
        self.procs: dict[str, tuple[subprocess.Popen, int, float, Any]] = {}

    def slots(self) -> int:
        n = self.cores
        return min(n, self.max_parallel) if self.max_parallel else n

    def used(self) -> int:
        return sum(r for _, r, _, _ in self.procs.values())

    def running(self) -> int:
        return len(self.procs)

    def can_start(self, run: RunSpec) -> bool:
        if self.max_parallel and len(self.procs) >= self.max_parallel:
            return False
        return not self.procs or self.used() + run.ranks <= self.cores

    def start(self, run: RunSpec) -> None:
        log = self.store.log_file(run.run_id)
        log.parent.mkdir(parents=True, exist_ok=True)
        f = open(log, "ab")
        self.procs[run.run_id] = (self.command.start(run.run_id, f), run.ranks, time.monotonic(), f)

    def poll(self) -> list[Outcome]:
        out = []
        for rid, (proc, _, t0, f) in list(self.procs.items()):
            rc = proc.poll()
            if rc is None:
                continue
            f.close()
            del self.procs[rid]
            out.append(classify(self.store, rid, rc, time.monotonic() - t0))
        return out

    def stop_all(self) -> None:
        for proc, *_ in self.procs.values():
            try:
                proc.send_signal(signal.SIGTERM)
            except ProcessLookupError:
                pass
        for proc, *_ in self.procs.values():
            _stop(proc, signalled=True)

    def close(self) -> None:
        for _, _, _, f in self.procs.values():
            f.close()


class DaskExecutor:
    """Runs as Dask tasks (:func:`run_job_task`) on a ``distributed.Client``."""

    def __init__(self, client: Any, store: Store, options: CampaignOptions, use_resources: bool | None = None,
                 owns: Sequence[Any] = ()):
        self.client = client
        self.store = store
        self.command = WorkerCommand.of(store, options)
        self.futures: dict[str, tuple[Any, float]] = {}
        self.owns = list(owns)
        if use_resources is None:
            workers = client.scheduler_info().get("workers", {}).values()
            use_resources = bool(workers) and all("cores" in (w.get("resources") or {}) for w in workers)
        self.use_resources = use_resources
        self._submitted = 0
        self._slots: tuple[int, float] | None = None

    def slots(self) -> int:
        now = time.monotonic()
        if self._slots is None or now - self._slots[1] > 2.0:
            info = self.client.scheduler_info().get("workers", {}).values()
            if self.use_resources:
                n = int(sum((w.get("resources") or {}).get("cores", 0) for w in info))
            else:
                n = sum(w.get("nthreads", 1) for w in info)
            self._slots = (max(1, n), now)
        return self._slots[0]

    def running(self) -> int:
        return len(self.futures)

    def can_start(self, run: RunSpec) -> bool:
        return True

    def start(self, run: RunSpec) -> None:
        self._submitted += 1
        kw = {"resources": {"cores": run.ranks}} if self.use_resources else {}
        fut = self.client.submit(run_job_task, self.command, run.run_id,
                                 key=f"silowf-run-{run.run_id}-{self._submitted}", pure=False, **kw)
        self.futures[run.run_id] = (fut, time.monotonic())

    def poll(self) -> list[Outcome]:
        out = []
        for rid, (fut, t0) in list(self.futures.items()):
            if not fut.done():
                continue
            del self.futures[rid]
            try:
                out.append(fut.result())
            except Exception as e:  # noqa: BLE001 - a lost worker or a task error: this run only
                out.append(Outcome(rid, OutcomeKind.FAILED, None, f"dask task failed: {type(e).__name__}: {e}",
                                   time.monotonic() - t0))
        return out

    def stop_all(self) -> None:
        for fut, _ in self.futures.values():
            fut.cancel()

    def close(self) -> None:
        for obj in self.owns:
            try:
                obj.close()
            except Exception:  # noqa: BLE001
                pass


# ---------------------------------------------------------------------------------------------------
# Dask clients


def _need_distributed():
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise InputError("--executor dask: the 'distributed' package is not installed "
                         "(pip install 'silowf[dask]')") from None


def jobqueue_kwargs(cluster: ClusterSpec, ranks_per_run: int) -> dict[str, Any]:
    cores_per_worker = max(1, cluster.cores // cluster.processes)
    if ranks_per_run > cores_per_worker:
        raise InputError(f"cluster: each Dask worker has {cores_per_worker} cores (cores {cluster.cores} / "
                         f"processes {cluster.processes}) but ranks_per_run is {ranks_per_run}")
    kw: dict[str, Any] = dict(cores=cluster.cores, processes=cluster.processes, memory=cluster.memory,
                              walltime=cluster.walltime, job_script_prologue=list(cluster.job_script_prologue),
                              job_extra_directives=list(cluster.job_extra_directives),
                              worker_extra_args=["--resources", f"cores={cores_per_worker}"],
                              job_name="silowf")
    for k in ("queue", "account", "python", "interface", "local_directory", "log_directory"):
        v = getattr(cluster, k)
        if v is not None:
            kw[k] = v
    if cluster.kind == "pbs" and "account" in kw:
        kw["account"] = kw.pop("account")
    return kw


def job_script(cluster: ClusterSpec, ranks_per_run: int, scheduler: str | None = None) -> str:
    """The batch script dask-jobqueue would submit for one job (SLURM or PBS), without submitting anything."""
    try:
        import dask_jobqueue
    except ImportError:
        raise InputError("--dry-run with a cluster section: the 'dask-jobqueue' package is not installed "
                         "(pip install 'silowf[dask]')") from None
    job_cls = {"slurm": dask_jobqueue.slurm.SLURMJob, "pbs": dask_jobqueue.pbs.PBSJob}[cluster.kind]
    kw = jobqueue_kwargs(cluster, ranks_per_run)
    job = job_cls(scheduler or "tcp://<scheduler-address>:8786", name="silowf-worker", **kw)
    return job.job_script()


def make_dask_executor(campaign: Campaign, store: Store, options: CampaignOptions,
                       client: Any = None) -> DaskExecutor:
    """A client for --scheduler, the campaign's cluster section, or (neither) a LocalCluster on this host."""
    if client is not None:
        return DaskExecutor(client, store, options)
    _need_distributed()
    from distributed import Client, LocalCluster

    scheduler = options.scheduler or campaign.executor.scheduler
    if scheduler:
        try:
            c = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as e:
            raise InputError(f"--scheduler {scheduler}: cannot connect ({e})") from None
        return DaskExecutor(c, store, options, owns=[c])
    if campaign.cluster is not None:
        try:
            import dask_jobqueue
        except ImportError:
            raise InputError("cluster: the 'dask-jobqueue' package is not installed (pip install "
                             "'silowf[dask]')") from None
        cls = {"slurm": dask_jobqueue.SLURMCluster, "pbs": dask_jobqueue.PBSCluster}[campaign.cluster.kind]
        cl = cls(**jobqueue_kwargs(campaign.cluster, campaign.ranks_per_run))
        cl.scale(jobs=campaign.cluster.jobs)
        c = Client(cl)
        return DaskExecutor(c, store, options, use_resources=True, owns=[c, cl])
    cores = os.cpu_count() or 1
    threads = min(cores, options.max_parallel) if options.max_parallel else cores
    cl = LocalCluster(n_workers=1, threads_per_worker=threads, processes=False, resources={"cores": cores},
                      dashboard_address=None)
    c = Client(cl)
    return DaskExecutor(c, store, options, use_resources=True, owns=[c, cl])


# ---------------------------------------------------------------------------------------------------
# Driving a campaign


def _fmt_s(s: float | None) -> str:
    if s is None or not math.isfinite(s):
        return "?"
    s = max(0, int(round(s)))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}h{m:02d}m" if h else (f"{m}m{sec:02d}s" if m else f"{sec}s")


class Progress:
    """One status line: runs done / running / failed / pending and an ETA (live on a terminal)."""

    def __init__(self, name: str, total: int, stream: TextIO | None = None, enabled: bool = True,
                 estimate_s: dict[str, float] | None = None):
        self.name = name
        self.total = total
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.monotonic()
        self.durations: list[float] = []
        self.estimate_s = estimate_s or {}
        self._last = ""
        self._last_t = 0.0

    def line(self, counts: dict[str, int], remaining: list[str], slots: int) -> str:
        el = time.monotonic() - self.t0
        if self.durations:
            per = sum(self.durations) / len(self.durations)
            eta = per * len(remaining) / max(1, min(slots, max(1, len(remaining))))
            eta_s = f"ETA {_fmt_s(eta)}"
        elif remaining and self.estimate_s:
            eta = sum(self.estimate_s.get(r, 0.0) for r in remaining) / max(1, slots)
            eta_s = f"ETA ≈{_fmt_s(eta)} (cost model)"
        else:
            eta_s = "ETA ?"
        done = counts.get("finished", 0)
        parts = [f"{done}/{self.total} finished", f"{counts.get('running', 0)} running"]
        if counts.get("failed"):
            parts.append(f"{counts['failed']} failed")
        if counts.get("interrupted"):
            parts.append(f"{counts['interrupted']} interrupted")
        parts.append(f"{counts.get('pending', 0)} pending")
        if counts.get("elsewhere"):
            parts.append(f"{counts['elsewhere']} running elsewhere")
        return f"campaign {self.name}: " + " · ".join(parts) + f" · {_fmt_s(el)} elapsed · {eta_s}"

    def update(self, counts: dict[str, int], remaining: list[str], slots: int, force: bool = False) -> None:
        if not self.enabled:
            return
        text = self.line(counts, remaining, slots)
        now = time.monotonic()
        if self.tty:
            if force or now - self._last_t > 0.5:
                self.stream.write("\r\033[K" + text)
                self.stream.flush()
                self._last_t = now
        else:
            key = text.split(" · ")[:-2]
            if force or key != self._last:
                self.stream.write(text + "\n")
                self.stream.flush()
                self._last = key

    def note(self, msg: str) -> None:
        if not self.enabled:
            return
        if self.tty:
            self.stream.write("\r\033[K")
        self.stream.write(msg + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()


@dataclass
class DriveResult:
    finished_now: list[str] = field(default_factory=list)
    already: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)       # run_id → message
    interrupted: dict[str, str] = field(default_factory=dict)
    skipped_failed: dict[str, str] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not (self.failed or self.interrupted or self.skipped_failed)


def drive(campaign: Campaign, store: Store, executor: Executor, retry_failed: bool = False,
          progress: Progress | None = None, on_change: Callable[[], None] | None = None,
          summary_every_s: float = 5.0, poll_s: float = 0.1,
          grow: Callable[[], list[RunSpec]] | None = None) -> DriveResult:
    """Run every run of ``campaign`` not finished on disk; return what happened. Stops cleanly on SIGINT/SIGTERM.

    ``grow``: called whenever runs have settled (an outcome came in, or a run held elsewhere was let go); the
    runs it returns are queued as well (adaptive repeats: :class:`silowf.campaign.adaptive.SeedPlanner`)."""
    res = DriveResult()
    by_id = campaign.by_id()
    states = store.states(campaign)
    queue: list[str] = []
    deferred: dict[str, float] = {}   # run_id → next check time (held by another process)
    for r in campaign.runs:
        st = states[r.run_id]
        if st.state == "finished":
            res.already.append(r.run_id)
        elif st.state == "running":
            deferred[r.run_id] = 0.0
        elif st.state == "failed" and not retry_failed:
            res.skipped_failed[r.run_id] = st.error or "failed"
        else:
            queue.append(r.run_id)
    live: set[str] = set()
    stop: list[int] = []

    def on_signal(signum, frame):
        stop.append(signum)

    old = {}
    for s in (signal.SIGINT, signal.SIGTERM):
        try:
            old[s] = signal.signal(s, on_signal)
        except ValueError:  # not the main thread
            pass

    def counts() -> dict[str, int]:
        return {"finished": len(res.finished_now) + len(res.already), "running": len(live),
                "failed": len(res.failed) + len(res.skipped_failed), "interrupted": len(res.interrupted),
                "pending": len(queue), "elsewhere": len(deferred)}

    last_summary = time.monotonic()
    try:
        while queue or live or deferred:
            if stop:
                raise RunInterrupted(f"campaign {campaign.name} stopped by signal {stop[0]}; runs in progress "
                                     "were stopped and will be redone by the same command")
            started = False
            while queue and executor.can_start(by_id[queue[0]]):
                rid = queue.pop(0)
                executor.start(by_id[rid])
                live.add(rid)
                started = True
            changed = started
            settled = False
            for o in executor.poll():
                live.discard(o.run_id)
                changed = settled = True
                if o.outcome is OutcomeKind.FINISHED:
                    res.finished_now.append(o.run_id)
                    if progress:
                        progress.durations.append(o.wall_s)
                elif o.outcome is OutcomeKind.ALREADY_FINISHED:
                    res.already.append(o.run_id)
                elif o.outcome is OutcomeKind.BUSY:
                    deferred[o.run_id] = time.monotonic() + 1.0
                elif o.outcome is OutcomeKind.SKIPPED_FAILED:
                    res.skipped_failed[o.run_id] = o.error or "failed"
                elif o.outcome is OutcomeKind.INTERRUPTED:
                    res.interrupted[o.run_id] = o.error or "interrupted"
                    if progress:
                        progress.note(f"run {o.run_id} ({by_id[o.run_id].label}) interrupted: {o.error}")
                else:
                    res.failed[o.run_id] = o.error or "failed"
                    if progress:
                        progress.note(f"run {o.run_id} ({by_id[o.run_id].label}) failed: {o.error}")
            now = time.monotonic()
            for rid, t in list(deferred.items()):
                if t > now:
                    continue
                if store.is_locked(rid):
                    deferred[rid] = now + 1.0
                    continue
                del deferred[rid]
                changed = settled = True
                st = store.state(rid)
                if st.state == "finished":
                    res.already.append(rid)
                elif st.state == "failed" and not retry_failed:
                    res.skipped_failed[rid] = st.error or "failed"
                else:
                    queue.append(rid)
            if settled and grow:
                for r in grow():
                    if r.run_id not in by_id:
                        by_id[r.run_id] = r
                        queue.append(r.run_id)
                        if progress:
                            progress.total += 1
            if progress:
                progress.update(counts(), queue + sorted(live), executor.slots(), force=changed)
            if on_change and (changed and now - last_summary > summary_every_s):
                on_change()
                last_summary = now
            if not changed:
                time.sleep(poll_s)
    except BaseException:
        executor.stop_all()
        for o in executor.poll():
            if o.outcome is OutcomeKind.FINISHED:
                res.finished_now.append(o.run_id)
        raise
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        executor.close()
        if progress:
            progress.update(counts(), [], 1)
            progress.close()
    return res
