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

from pathlib import Path
from typing import Any, Callable, Sequence

from .spec import Campaign, RunSpec, campaign_from_dict, load_campaign
from .store import RunState, Store

__all__ = ["Campaign", "RunSpec", "RunState", "Store", "campaign_from_dict", "load_campaign", "run_campaign",
           "campaign_status", "write_report", "out_root_for", "plan_estimate", "check_engines"]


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


def run_campaign(campaign: Campaign | str | Path, out_root: str | Path | None = None, executor: str | None = None,
                 scheduler: str | None = None, max_parallel: int | None = None, retry_failed: bool = False,
                 runner: str | None = None, client: Any = None, progress: bool = True,
                 extra_path: list[str] | None = None, check: bool | None = None,
                 cores: int | None = None, on_change: Callable[[], None] | None = None,
                 sweeps: list[str] | None = None):
    """Run every run not yet finished on disk; returns a :class:`~silowf.campaign.executors.DriveResult`.

    ``executor``: 'local' (default, or the file's ``executor.kind``) or 'dask'. ``runner``: 'module:function'
    with :func:`silowf.runner.run_scene`'s signature, instead of the real runner (tests). ``client``: an
    existing ``distributed.Client`` for the dask executor. ``extra_path``: prepended to the workers'
    PYTHONPATH. ``sweeps``: run only the runs of the sweep blocks with these names; campaign.json and
    summary.csv still cover the whole campaign. Cases with adaptive repeats get their seeds as
    :mod:`silowf.campaign.adaptive` decides from the runs on disk, while the campaign runs; OUT_ROOT/stopping.csv
    says why each stopped.
    """
    from . import adaptive
    from . import executors as X
    from . import summary

    if not isinstance(campaign, Campaign):
        campaign = load_campaign(campaign)
    store = Store(out_root_for(campaign, out_root))
    planner = adaptive.SeedPlanner(campaign, store)
    campaign = planner.plan().campaign
    todo = campaign.select_sweeps(sweeps) if sweeps else campaign
    kind = executor or ("dask" if client is not None else campaign.executor.kind)
    if check is None:
        check = runner is None and kind == "local"
    if check:
        check_engines(todo)
    max_parallel = max_parallel or campaign.executor.max_parallel
    options = {"wall_time_limit_s": campaign.executor.wall_time_limit_s,
               "hang_timeout_s": campaign.executor.hang_timeout_s}
    store.write_plan(campaign, options)
    if kind == "dask":
        ex = X.make_dask_executor(todo, store, scheduler, retry_failed, runner, max_parallel, client=client,
                                  extra_path=extra_path)
    else:
        if scheduler:
            from ..errors import InputError
            raise InputError("--scheduler: only with --executor dask")
        ex = X.LocalExecutor(store, retry_failed, runner, max_parallel=max_parallel, cores=cores,
                             extra_path=extra_path)
    est = None
    if progress:
        try:
            est = plan_estimate(todo)["per_run_wall_s"]
        except Exception:  # noqa: BLE001 - the estimate is only for the ETA
            est = None
    prog = X.Progress(campaign.name, len(todo.runs), enabled=progress, estimate_s=est)

    def refresh() -> None:
        summary.write(campaign, store)
        if on_change:
            on_change()

    def grow() -> list[RunSpec]:
        """The seeds the adaptive cases gained since the last plan (in the selected sweeps), scenes written."""
        nonlocal campaign
        new = planner.plan().campaign
        known = campaign.by_id()
        if len(new.runs) != len(campaign.runs):
            store.write_plan(new, options)
        campaign = new
        return [r for r in new.runs if r.run_id not in known and (not sweeps or r.sweep in sweeps)]

    try:
        res = X.drive(todo, store, ex, retry_failed=retry_failed, progress=prog, on_change=refresh,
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

