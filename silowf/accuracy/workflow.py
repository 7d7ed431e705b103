"""``silowf bench accuracy`` as a function: plan, run (resumably), measure, tabulate, recommend."""

from __future__ import annotations

import os
import platform
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from ..errors import InputError
from .config import AXES, default_config, quick_config
from .drift import drift_table
from .pareto import pareto_figure
from .points import build_points
from .recommend import recommend
from .report import write_tables
from .running import estimate_study, run_study
from .table import collect, summarise

def study(quick: bool = False, out: str | Path | None = None, axes: Sequence[str] | None = None,
          budget: float = 0.05, metric: str = "peak_flow", max_parallel: int | None = None, dry_run: bool = False,
          quiet: bool = False, command: str | None = None) -> dict[str, Any]:
    cfg = quick_config() if quick else default_config()
    axes = list(axes) if axes else [a for a in AXES if a in cfg.axes or a == "cg" or (a == "aspect" and cfg.aspect_points)]
    bad = [a for a in axes if a not in AXES]
    if bad:
        raise InputError(f"--axes: unknown axis {', '.join(bad)} (allowed: {', '.join(AXES)})")
    out = Path(out or f"runs/accuracy-{cfg.name}")
    points = build_points(cfg, axes)
    est = estimate_study(cfg, points)
    msg = (f"accuracy: {cfg.name} study, axes {', '.join(axes)}: {est['runs']} runs, estimated "
           f"{est['cpu_s'] / 3600:.2g} CPU-h ≈ {est['wall_s_2_cores'] / 60:.0f} min on 2 idle cores "
           "(silowf.cost.estimate)")
    print(msg, file=sys.stderr)
    if dry_run:
        return {"estimate": est}
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    run_study(cfg, points, out, max_parallel=max_parallel, quiet=quiet)
    rows = collect(cfg, points, out, quiet=quiet)
    drift = drift_table(cfg, points, out)
    table = summarise(cfg, points, rows, drift)
    meta = {"config": cfg.name, "date": time.strftime("%Y-%m-%d %H:%M"),
            "machine": f"{platform.node()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the end",
            "command": command or f"silowf bench accuracy{' --quick' if quick else ''} -o {out}"}
    runs_csv, tab_csv, md = write_tables(table, rows, out, meta)
    fig = pareto_figure(table, out / "pareto.png", budget)
    recs = [recommend(table, budget, metric)]
    for m in ("initial_flow", "phi_settled", "orifice_phi", "orifice_vz"):
        if m != metric:
            recs.append(recommend(table, budget, m))
    from .. import atomic
    atomic.write_text(out / "recommendation.txt", "\n".join(recs) + "\n")
    atomic.write_json(out / "accuracy_meta.json", {**meta, "estimate": est, "elapsed_wall_s": time.time() - t0,
                                                    "axes": axes, "budget": budget})
    print(recs[0])
    for f in (runs_csv, tab_csv, md, fig, out / "recommendation.txt"):
        print(f"wrote {f}")
    return {"table": table, "rows": rows, "recommendation": recs, "out": out, "estimate": est}
