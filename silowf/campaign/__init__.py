"""Campaigns: a YAML sweep over scenes, run resumably on this machine or on a Dask cluster.

Python API (the CLI ``silowf campaign run|status|report`` is a thin layer over it)::

    from silowf.campaign import load_campaign, run_campaign, campaign_status, write_report
    c = load_campaign("campaigns/ci.yaml")          # validated and expanded; InputError on bad input
    result = run_campaign(c)                         # OUT_ROOT defaults to campaigns/ci.out/
    status = campaign_status(c)                      # {run_id: RunState}, decided from disk
    files = write_report(c)                          # summary.csv/.parquet + figures (PNG by default + CSV)

See ``docs/campaigns.md`` for the file format and the resume rules.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any, Sequence

from .options import RUN_SCENE, CampaignOptions, ExecutorKind, RunnerRef
from .spec import Campaign, RunSpec, campaign_from_dict, load_campaign
from .store import RunState, Store

__all__ = ["Campaign", "CampaignOptions", "ExecutorKind", "RunSpec", "RunState", "RunnerRef", "Store",
           "campaign_from_dict", "load_campaign", "run_campaign", "campaign_status", "write_report", "out_root_for",
           "plan_estimate", "check_engines"]


def out_root_for(campaign: Campaign, out_root: str | Path | None = None) -> Path:
    return Path(out_root) if out_root is not None else campaign.default_out_root()


def plan_estimate(campaign: Campaign) -> dict[str, float]:
    """Summed :func:`silowf.cost.estimate` over the campaign's runs (grain-steps, wall and CPU seconds)."""
    from ..cost import estimate

    tot = {"grain_steps": 0.0, "wall_s": 0.0, "cpu_s": 0.0}
    per: dict[str, float] = {}
    for r in campaign.runs:
        e = estimate(r.scene, r.ranks)
        for k in tot:
            tot[k] += e[k]
        per[r.run_id] = e["wall_s"]
    tot["per_run_wall_s"] = per  # type: ignore[assignment]
    return tot


def check_engines(campaign: Campaign) -> None:
    """Check, before anything runs, that the engine can run each case (InputError otherwise)."""
    from ..runner import check_engine

    seen = set()
    for r in campaign.runs:
        if r.case_id in seen:
            continue
        seen.add(r.case_id)
        check_engine(r.scene, r.scene.engine, r.ranks)


def run_campaign(campaign: Campaign | str | Path, out_root: str | Path | None = None,
                 options: CampaignOptions | None = None, *, client: Any = None, **option_values: Any):
    """Run every run not yet finished on disk; returns a :class:`~silowf.campaign.executors.DriveResult`.

    ``options``: a :class:`~silowf.campaign.options.CampaignOptions` (executor, scheduler, max_parallel,
    retry_failed, runner — a :class:`~silowf.campaign.options.RunnerRef` to a function with
    :func:`silowf.runner.run_scene`'s signature, instead of the real runner —, cores, check, extra_path,
    sweeps, progress, on_change); keywords of the same names replace its fields
    (``run_campaign(c, max_parallel=2)``). ``client``: an existing ``distributed.Client`` for the dask executor.
    With ``sweeps``, only the runs of those sweep blocks run; campaign.json and summary.csv still cover the
    whole campaign. Cases with adaptive repeats get their seeds as :mod:`silowf.campaign.adaptive` decides from
    the runs on disk, while the campaign runs; OUT_ROOT/stopping.csv says why each stopped.
    """
    from . import adaptive
    from . import executors as X
    from . import summary

    opts = replace(options or CampaignOptions(), **option_values)
    if not isinstance(campaign, Campaign):
        campaign = load_campaign(campaign)
    store = Store(out_root_for(campaign, out_root))
    planner = adaptive.SeedPlanner(campaign, store)
    campaign = planner.plan().campaign
    sweeps = opts.sweeps
    todo = campaign.select_sweeps(list(sweeps)) if sweeps else campaign
    kind = opts.executor_kind(campaign.executor.kind, client)
    check = opts.check if opts.check is not None else opts.runner == RUN_SCENE and kind is ExecutorKind.LOCAL
    if check:
        check_engines(todo)
    opts = replace(opts, max_parallel=opts.max_parallel or campaign.executor.max_parallel)
    run_limits = campaign.executor.run_limits()
    store.write_plan(campaign, run_limits)
    ex: X.Executor = (X.make_dask_executor(todo, store, opts, client=client) if kind is ExecutorKind.DASK
                      else X.LocalExecutor(store, opts))
    est = None
    if opts.progress:
        try:
            est = plan_estimate(todo)["per_run_wall_s"]
        except Exception:  # noqa: BLE001 - the estimate is only for the ETA
            est = None
    prog = X.Progress(campaign.name, len(todo.runs), enabled=opts.progress, estimate_s=est)

    def refresh() -> None:
        summary.write(campaign, store)
        if opts.on_change:
            opts.on_change()

    def grow() -> list[RunSpec]:
        """The seeds the adaptive cases gained since the last plan (in the selected sweeps), scenes written."""
        nonlocal campaign
        new = planner.plan().campaign
        known = campaign.by_id()
        if len(new.runs) != len(campaign.runs):
            store.write_plan(new, run_limits)
        campaign = new
        return [r for r in new.runs if r.run_id not in known and (not sweeps or r.sweep in sweeps)]

    try:
        res = X.drive(todo, store, ex, retry_failed=opts.retry_failed, progress=prog, on_change=refresh,
                      grow=grow if campaign.adaptive else None)
    finally:
        try:
            summary.write(campaign, store)
            adaptive.write_stopping(planner.plan(), store)
        except Exception:  # noqa: BLE001 - never hide the campaign's own outcome
            pass
    return res


def campaign_status(campaign: Campaign, out_root: str | Path | None = None) -> dict[str, RunState]:
    """{run_id: RunState} of every planned run (adaptive cases: the seeds planned so far)."""
    from .adaptive import plan

    store = Store(out_root_for(campaign, out_root))
    return store.states(plan(campaign, store).campaign)


def write_report(campaign: Campaign, out_root: str | Path | None = None, out_dir: str | Path | None = None,
                 formats: Sequence[str] = ("png",)) -> list[Path]:
    """summary.csv/.parquet, the generic campaign figures and the trend test (``trend.csv``), then the products of
    the campaign's study (its file's ``study:``, :mod:`silowf.studies.registry`), each figure in ``formats`` with
    its CSV, under OUT_ROOT/figures (or ``out_dir``), drawn under silowf's style."""
    from .. import styles
    from ..studies import ReportInput
    from ..studies.registry import get_study
    from . import adaptive, figures, summary, trend

    study = get_study(campaign.spec.study)
    store = Store(out_root_for(campaign, out_root))
    seed_plan = adaptive.plan(campaign, store)  # adaptive cases: their planned seeds, and stopping.csv
    campaign = seed_plan.campaign
    csv, pq, df = summary.write(campaign, store)
    out = Path(out_dir) if out_dir else store.root / "figures"
    files = [csv] + ([pq] if pq else []) + [p for p in [adaptive.write_stopping(seed_plan, store)] if p]
    with styles.style():
        files += figures.make_all(campaign, store, df, out, formats)
        files += trend.trend(store, df, out)
        files += study.products(ReportInput(campaign, store, df, out, tuple(formats)))
    return files

