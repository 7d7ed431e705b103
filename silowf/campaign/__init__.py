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
    summary.csv still cover the whole campaign.
    """
    from . import executors as X
    from . import summary

    if not isinstance(campaign, Campaign):
        campaign = load_campaign(campaign)
    store = Store(out_root_for(campaign, out_root))
    todo = campaign.select_sweeps(sweeps) if sweeps else campaign
    kind = executor or ("dask" if client is not None else campaign.executor.kind)
    if check is None:
        check = runner is None and kind == "local"
    if check:
        check_engines(todo)
    max_parallel = max_parallel or campaign.executor.max_parallel
    store.write_plan(campaign, {"wall_time_limit_s": campaign.executor.wall_time_limit_s,
                                "hang_timeout_s": campaign.executor.hang_timeout_s})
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

    try:
        res = X.drive(todo, store, ex, retry_failed=retry_failed, progress=prog, on_change=refresh)
    finally:
        try:
            summary.write(campaign, store)
        except Exception:  # noqa: BLE001 - never hide the campaign's own outcome
            pass
    return res


def campaign_status(campaign: Campaign, out_root: str | Path | None = None) -> dict[str, RunState]:
    return Store(out_root_for(campaign, out_root)).states(campaign)


def write_report(campaign: Campaign, out_root: str | Path | None = None, out_dir: str | Path | None = None,
                 formats: Sequence[str] = ("png",)) -> list[Path]:
    """summary.csv/.parquet and the campaign figures (each in ``formats``, with its CSV) under OUT_ROOT/figures
    (or ``out_dir``), drawn under silowf's style."""
    from .. import styles
    from . import bulk, figures, summary

    store = Store(out_root_for(campaign, out_root))
    csv, pq, df = summary.write(campaign, store)
    out = Path(out_dir) if out_dir else store.root / "figures"
    files = [csv] + ([pq] if pq else [])
    with styles.style():
        files += figures.make_all(campaign, store, df, out, formats)
        files += bulk.make_all(campaign, store, df, out, formats)
    return files

