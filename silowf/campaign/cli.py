"""``silowf campaign run|status|report``: registered on the main parser by :func:`register`."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import InputError, SilowfError
from ..styles import FORMATS, parse_formats

if TYPE_CHECKING:  # pragma: no cover - names for the annotations only
    from .options import CampaignOptions, ExecutorKind


class CampaignFailed(SilowfError):
    """Some runs failed or were interrupted (the others ran); exit status 1."""

    exit_status = 1


def _load(a: argparse.Namespace):
    from .spec import load_campaign

    return load_campaign(Path(a.file))  # refuses a missing file, a folder, a FIFO or a device, naming it


def _out(c, a) -> Path:
    from . import out_root_for

    return out_root_for(c, a.output)


def _fmt(x: Any, spec: str = ".4g") -> str:
    if x is None or (isinstance(x, float) and x != x):
        return "-"
    if isinstance(x, float):
        return format(x, spec)
    return str(x)


def _plan_text(c, out: Path, max_parallel: int | None = None, kind: str = "local") -> str:
    """The campaign's size and its estimate (silowf.cost): grain-steps, CPU-hours, the wall time with the runs at
    once that will be used (local: cores // ranks_per_run capped by ``max_parallel``; a Dask batch cluster: its
    workers' cores // ranks_per_run; never less than the longest run), and the throughput model of each kind of
    run, calibrated on this host or not."""
    import os

    from ..cost import campaign_models
    from . import plan_estimate
    from .executors import _fmt_s

    lines = [f"campaign {c.name}: {len(c.runs)} runs in {c.n_cases} cases → {out}"]
    if c.duplicates:
        lines.append(f"  ({c.duplicates} duplicate runs — same resolved scene — merged)")
    try:
        e = plan_estimate(c)
        ranks = max(1, c.ranks_per_run)
        cl = c.cluster if kind == "dask" else None
        if cl is not None:
            at_once = cl.jobs * cl.processes * max(1, cl.cores // cl.processes // ranks)
            wall, where = e["cpu_s"] / ranks / at_once, f"on the cluster ({cl.jobs} jobs of {cl.cores} cores)"
        else:
            at_once = max(1, (os.cpu_count() or 1) // ranks)
            at_once = min(at_once, max_parallel) if max_parallel else at_once
            wall, where = e["wall_s"] / at_once, "here"
        longest = max(e["per_run_wall_s"].values(), default=0.0)
        bound = f" (the longest run alone: {_fmt_s(longest)})" if longest > wall else ""
        lines.append(f"  estimate (silowf.cost; engine time only): {e['grain_steps']:.3g} grain-steps, "
                     f"{e['cpu_s'] / 3600:.3g} CPU-h; ≈ {_fmt_s(max(wall, longest))} wall {where} with {at_once} "
                     f"run(s) at a time{bound}")
        for m, n in campaign_models(c.runs):
            lines.append(f"  model for {n} run(s): {m.text()}")
    except Exception:  # noqa: BLE001
        pass
    return "\n".join(lines)


def _options(a: argparse.Namespace, file_kind: str) -> tuple["CampaignOptions", "ExecutorKind"]:
    """``campaign run``'s flags, typed, and the executor they choose (InputError naming the flag)."""
    from .options import RUN_SCENE, CampaignOptions, RunnerRef

    if a.max_parallel is not None and not 1 <= a.max_parallel <= 4096:
        raise InputError(f"--max-parallel: must be within 1–4096 (got {a.max_parallel})")
    options = CampaignOptions(executor=a.executor, scheduler=a.scheduler, max_parallel=a.max_parallel,
                              retry_failed=a.retry_failed, progress=not a.quiet, sweeps=a.sweep or (),
                              runner=RunnerRef.from_arg(a.runner) if a.runner else RUN_SCENE)
    kind = options.executor_kind(file_kind)
    if a.scheduler:
        from .spec import SCHEDULER
        try:
            SCHEDULER.check(a.scheduler)
        except ValueError as e:
            raise InputError(f"--scheduler: {e}") from None
    return options, kind


def _cmd_run(a: argparse.Namespace) -> int:
    from . import run_campaign
    from .executors import job_script
    from .store import JOB_SCRIPT, Store

    full = _load(a)
    out = _out(full, a)
    c = full.select_sweeps(a.sweep) if a.sweep else full
    options, executor = _options(a, c.executor.kind)
    kind = executor.value
    if a.dry_run:
        from .adaptive import describe as describe_seeds, plan as plan_seeds
        Store(out).check_usable()
        seeds = plan_seeds(c, Store(out))  # adaptive repeats: the seeds planned from the runs on disk
        c = seeds.campaign
        print("\n".join([_plan_text(c, out, a.max_parallel or c.executor.max_parallel, kind), *describe_seeds(seeds)]))
        states = Store(out).states(c) if out.exists() else {}
        todo = [r for r in c.runs if states.get(r.run_id) is None or states[r.run_id].state != "finished"]
        print(f"  {len(c.runs) - len(todo)} finished on disk, {len(todo)} to run (executor {kind})")
        for r in c.runs[:50]:
            st = states.get(r.run_id)
            print(f"  {r.run_id}  {st.state if st else 'pending':<11} case {r.case_index:>3} rep {r.repeat} "
                  f"seed {r.seed:<8} {r.label}")
        if len(c.runs) > 50:
            print(f"  … {len(c.runs) - 50} more")
        if kind == "dask" and c.cluster is not None:
            script = job_script(c.cluster, c.ranks_per_run, a.scheduler)
            path = out / JOB_SCRIPT.format(kind=c.cluster.kind)
            from .. import atomic
            atomic.write_text(path, script)
            print(f"{c.cluster.kind.upper()} job script for {c.cluster.jobs} job(s) (dask-jobqueue) → {path}")
            print(script)
        elif kind == "dask":
            print("  (no cluster section: the Dask executor connects to --scheduler or starts a LocalCluster)")
        return 0
    print(_plan_text(c, out, a.max_parallel or c.executor.max_parallel, kind), file=sys.stderr)
    res = run_campaign(full, out, options)
    print(f"campaign {c.name}: {len(res.finished_now)} runs finished now, {len(res.already)} already finished, "
          f"{len(res.failed)} failed, {len(res.interrupted)} interrupted, {len(res.skipped_failed)} failed "
          f"earlier (not retried) → {out / 'summary.csv'}")
    bad = {**res.failed, **res.interrupted, **res.skipped_failed}
    if bad:
        by_id = {r.run_id: r for r in c.runs + c.reserve}  # with the seeds adaptive cases gained
        for rid, msg in list(bad.items())[:20]:
            print(f"  {rid} ({by_id[rid].label}, seed {by_id[rid].seed}): {msg}", file=sys.stderr)
        hint = " (retry failed runs with --retry-failed)" if res.skipped_failed or res.failed else ""
        raise CampaignFailed(f"{len(bad)} of {len(c.runs)} runs did not finish{hint}; see "
                             f"{out / 'summary.csv'} and {out / 'logs'}")
    return 0


def status_table(c, states) -> str:
    from .store import STATES

    counts = {s: 0 for s in STATES}
    for st in states.values():
        counts[st.state] += 1
    lines = [f"campaign {c.name}: {len(c.runs)} runs — " + ", ".join(f"{counts[s]} {s}" for s in STATES)]
    hdr = f"{'run_id':<16}  {'status':<11} {'case':>4} {'rep':>3} {'seed':>8} {'wall_s':>7} {'initial':>8} " \
          f"{'peak':>8} {'ratio':>6} {'regime':<12} parameters"
    lines.append(hdr)
    for r in c.runs:
        st = states[r.run_id]
        s = st.summary or {}
        fin = st.state == "finished"
        lines.append(f"{r.run_id:<16}  {st.state:<11} {r.case_index:>4} {r.repeat:>3} {r.seed:>8} "
                     f"{_fmt(s.get('wall_time_s') if fin else None, '.1f'):>7} "
                     f"{_fmt(s.get('initial_flow_rate_grains_per_s') if fin else None):>8} "
                     f"{_fmt(s.get('peak_flow_rate_grains_per_s') if fin else None):>8} "
                     f"{_fmt(s.get('flow_rate_ratio') if fin else None, '.3f'):>6} "
                     f"{_fmt(s.get('flow_rate_classification') if fin else None):<12} {r.label}")
    bad = [(r, states[r.run_id]) for r in c.runs if states[r.run_id].state in ("failed", "interrupted")]
    if bad:
        lines.append("problems:")
        for r, st in bad:
            lines.append(f"  {r.run_id} {st.state}: {st.error or '(no message)'}")
    running = [(r, states[r.run_id]) for r in c.runs if states[r.run_id].state == "running"]
    for r, st in running:
        lines.append(f"  {r.run_id} running ({st.holder or 'lock held'})")
    return "\n".join(lines)


def _cmd_status(a: argparse.Namespace) -> int:
    from .store import Store

    c = _load(a)
    out = _out(c, a)
    store = Store(out)
    if not out.is_dir():
        if a.json:
            print(json.dumps({"campaign": c.name, "out_root": str(out), "runs": {r.run_id: "pending" for r in c.runs}}))
        else:
            print(f"campaign {c.name}: nothing run yet ({out} does not exist); {len(c.runs)} runs pending")
        return 0
    store.check_usable()
    from .adaptive import describe as describe_seeds, plan as plan_seeds
    while True:
        seeds = plan_seeds(c, store)  # adaptive repeats: the seeds planned from the runs on disk
        states = store.states(seeds.campaign)
        if a.json:
            print(json.dumps({"campaign": c.name, "out_root": str(out),
                              "runs": {rid: {"state": st.state, "error": st.error} for rid, st in states.items()}},
                             indent=1))
        else:
            text = "\n".join([status_table(seeds.campaign, states), *describe_seeds(seeds)])
            stale = store.stale_run_dirs(c)
            if stale:
                text += (f"\n({len(stale)} run director{'y' if len(stale) == 1 else 'ies'} in {out / 'runs'} "
                         "belong to no run of this campaign file — an earlier version of it?)")
            if a.watch and sys.stdout.isatty():
                sys.stdout.write("\033[H\033[J")
            print(text, flush=True)
        if not a.watch or all(st.state in ("finished", "failed") for st in states.values()) or \
                not any(st.state == "running" for st in states.values()):
            return 0
        time.sleep(a.interval)


def _cmd_report(a: argparse.Namespace) -> int:
    from . import write_report

    formats = parse_formats(a.format)  # refused before anything is read or written
    c = _load(a)
    out = _out(c, a)
    if not out.is_dir():
        raise InputError(f"report: {out} does not exist (run the campaign first, or give -o)")
    from .store import Store
    Store(out).check_usable()
    for f in write_report(c, out, a.figures, formats=formats):
        print(f"wrote {f}")
    return 0


def _cmd_submit(a: argparse.Namespace) -> int:
    from .slurm import ArrayOptions, write_submission
    from .store import Store

    if not a.slurm_array:
        raise InputError("campaign submit: give --slurm-array (an sbatch job array over the pending runs); for "
                         "a Dask cluster use 'campaign run --executor dask'")
    c = _load(a)
    opts = ArrayOptions(max_parallel=a.max_parallel, partition=a.partition, time=a.time, account=a.account,
                        mpi_launcher=a.mpi_launcher, python=a.python, retry_failed=a.retry_failed)
    sub = write_submission(c, Store(_out(c, a)), opts, Path(a.script) if a.script else None, a.sweep)
    if a.print:
        print(sub.text, end="")
    print(f"campaign {c.name}: {len(sub.runs)} run(s) in a job array → {sub.script} (run list {sub.run_list}); "
          f"submit it with: sbatch {sub.script}", file=sys.stderr if a.print else sys.stdout)
    return 0


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``campaign`` with sub-verbs run/status/report to the main parser's subparsers."""
    p = subparsers.add_parser("campaign", help="run, inspect and report a campaign (a YAML sweep of scenes)",
                              description="Campaigns: sweeps over scenes, resumable; see docs/campaigns.md")
    sub = p.add_subparsers(dest="campaign_command", required=True)

    r = sub.add_parser("run", help="run every run of the campaign not yet finished on disk")
    r.add_argument("file", help="campaign YAML file")
    r.add_argument("-o", "--output", help="OUT_ROOT (default: <file stem>.out next to the file)")
    r.add_argument("--executor", choices=["local", "dask"], default=None,
                   help="local subprocesses (default) or a Dask scheduler")
    r.add_argument("--scheduler", default=None, help="Dask scheduler address (with --executor dask)")
    r.add_argument("--max-parallel", type=int, default=None,
                   help="runs at once (local; default: cores // ranks_per_run)")
    r.add_argument("--retry-failed", action="store_true", help="also redo runs that failed before")
    r.add_argument("--sweep", action="append", metavar="NAME", default=None,
                   help="run only the sweep blocks with this name (repeatable); the other runs stay as they are")
    r.add_argument("--dry-run", action="store_true",
                   help="validate and list the runs (and write the dask-jobqueue job script); run nothing")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress line")
    r.add_argument("--runner", default=None, help=argparse.SUPPRESS)  # tests: module:function
    r.set_defaults(func=_cmd_run)

    s = sub.add_parser("status", help="table of runs: finished / running / failed / interrupted / pending")
    s.add_argument("file")
    s.add_argument("-o", "--output")
    s.add_argument("--json", action="store_true")
    s.add_argument("--watch", action="store_true", help="refresh until no run is running")
    s.add_argument("--interval", type=float, default=2.0)
    s.set_defaults(func=_cmd_status)

    rep = sub.add_parser("report", help="summary.csv/.parquet and campaign figures (+ the CSV of each)")
    rep.add_argument("file")
    rep.add_argument("-o", "--output")
    rep.add_argument("--figures", default=None, help="figure folder (default OUT_ROOT/figures)")
    rep.add_argument("--format", default="png",
                     help=f"figure formats, comma-separated: {', '.join(FORMATS)} (default png)")
    rep.set_defaults(func=_cmd_report)

    sb = sub.add_parser("submit", help="write an sbatch job array over the runs still to do (SLURM, no Dask)",
                        description="Writes OUT_ROOT/slurm/array.sh: array task i runs the i-th run still to do "
                                    "with the campaign worker (lock, resume); see docs/campaigns.md")
    sb.add_argument("file")
    sb.add_argument("-o", "--output", help="OUT_ROOT (default: <file stem>.out next to the file)")
    sb.add_argument("--slurm-array", action="store_true", help="a SLURM job array (the route offered)")
    sb.add_argument("--max-parallel", type=int, default=None, help="array tasks at once (--array=0-N%%M)")
    sb.add_argument("--partition", default=None, help="SLURM partition (default: cluster.queue, else SLURM's)")
    sb.add_argument("--time", default=None, help="per task, HH:MM:SS or D-HH:MM:SS (default: cluster.walltime)")
    sb.add_argument("--account", default=None, help="SLURM account (default: cluster.account)")
    sb.add_argument("--mpi-launcher", default=None,
                    help="MPI launcher for ranks_per_run > 1, {np} = ranks: 'srun', 'mpirun -np {np}' (exported "
                         "as SILOWF_MPI_LAUNCHER; default: OpenMPI's mpirun)")
    sb.add_argument("--python", default=None, help="python on the compute nodes (default: this one)")
    sb.add_argument("--retry-failed", action="store_true", help="also submit runs that failed before")
    sb.add_argument("--sweep", action="append", metavar="NAME", default=None,
                    help="only the runs of the sweep blocks with this name (repeatable)")
    sb.add_argument("--script", default=None, help="write the script here (a new file, or one silowf wrote)")
    sb.add_argument("--print", action="store_true", help="also print the script")
    sb.set_defaults(func=_cmd_submit)
    return p
