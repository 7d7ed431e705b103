"""Running the study: its campaigns (resumable), each run's peak RSS, and the study's cost estimate."""

from __future__ import annotations

import os
import resource
import sys
from pathlib import Path

from ..rundir import ACCURACY_RUSAGE
from .config import StudyConfig
from .points import Point, campaigns

def run_with_rusage(scene, run_dir, **kw):
    """:func:`silowf.runner.run_scene`, then the engine child's peak RSS into ``accuracy_rusage.json``.

    The campaign worker is a fresh process per run, so RUSAGE_CHILDREN's ``ru_maxrss`` is the largest
    engine process of this run (with MPI: the largest rank, mpirun included)."""
    from .. import atomic
    from ..runner import run_scene

    s = run_scene(scene, run_dir, **kw)
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    atomic.write_json(Path(run_dir) / ACCURACY_RUSAGE,
                      {"child_maxrss_kib": ru.ru_maxrss, "child_cpu_s": ru.ru_utime + ru.ru_stime})
    return s


def run_study(cfg: StudyConfig, points: list[Point], out: Path, max_parallel: int | None = None,
              quiet: bool = False) -> dict[str, Path]:
    """Run (or resume) the study's campaigns under ``out/campaigns/<name>``; returns name → out root."""
    from ..campaign import RunnerRef, run_campaign

    roots = {}
    for name, c in campaigns(cfg, points):
        root = out / "campaigns" / name
        if not quiet:
            print(f"accuracy: campaign {name}: {len(c.runs)} runs → {root}", file=sys.stderr)
        run_campaign(c, out_root=root, runner=RunnerRef.of(run_with_rusage), check=True,
                     max_parallel=max_parallel or c.executor.max_parallel or max(1, (os.cpu_count() or 1) // c.spec.ranks_per_run),
                     progress=not quiet)
        roots[name] = root
    return roots


def estimate_study(cfg: StudyConfig, points: list[Point]) -> dict[str, float]:
    """Predicted CPU seconds of the study's runs from :func:`silowf.cost.estimate`."""
    from ..cost import estimate

    tot_cpu, n = 0.0, 0
    for _name, c in campaigns(cfg, points):
        for r in c.runs:
            e = estimate(r.scene, r.ranks)
            tot_cpu += e["cpu_s"] + 5.0  # + the worker's Python start-up and post-processing (≈ 3–5 s measured)
            n += 1
    return {"runs": n, "cpu_s": tot_cpu, "wall_s_2_cores": tot_cpu / min(2, os.cpu_count() or 1)}
