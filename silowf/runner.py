"""One run: scene → run directory → engine → parsed trajectory, discharge.csv and summary.json.

A run directory's ``summary.json`` is written first with ``status: running`` and last with the final
status, atomically, so a run that crashed, failed or was interrupted is never mistaken for a finished
one: only ``status == "finished"`` means the outputs are complete (see :func:`silowf.rundir.is_finished`).
The first summary reserves :data:`~silowf.rundir.SUMMARY_RESERVE_BYTES` on disk so that, on a full disk,
the final one is written in place. The folder is claimed and marked first (:mod:`silowf.rundir`, which also says
what ``overwrite`` may remove).
"""

from __future__ import annotations

import math
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from . import atomic, cost, rundir
from .engines import Engine, get_engine
from .errors import EngineError, InputError, RunInterrupted, SilowfError
from .progress import ProgressBar, RunProgress
from .rundir import (DISCHARGE_CSV, DUMP_DIR, DUMP_FILES, ENGINE_LOG, SCENE_COPY, SUMMARY, TRAJECTORY, RunKind,
                     RunStatus, RunSummary)
from .resolved import ResolvedRecord
from .scene import Scene, canonical_scene, scene_from_dict, scene_hash

#: Most MPI ranks (threads for the reference engine) a run may ask for.
MAX_RANKS = 256


def ranks_option(value: str | int) -> int:
    """``--np``: a whole number of MPI ranks (threads for the reference engine), 1 to MAX_RANKS."""
    whole = type(value) is int or (isinstance(value, str) and value.strip().lstrip("+-").isdigit())
    ranks = int(value) if whole else None
    if ranks is None or not 1 <= ranks <= MAX_RANKS:
        raise InputError(f"--np: must be a whole number of ranks from 1 to {MAX_RANKS} (got {value!r})")
    return ranks


def seconds_option(option: str, value: str | float | None) -> float | None:
    """A time limit in seconds, finite and > 0; None (not given) means no limit."""
    if value is None:
        return None
    try:
        seconds = float(value)
    except (TypeError, ValueError):
        seconds = math.nan
    if isinstance(value, bool) or not (math.isfinite(seconds) and seconds > 0):
        raise InputError(f"{option}: must be a finite number of seconds > 0 (got {value!r})")
    return seconds


def scene_for_engine(scene: Scene, engine: str | None) -> Scene:
    """The scene to run with ``engine`` (None: its own); InputError naming --engine if it cannot be."""
    if engine is None or engine == scene.engine:
        return scene
    get_engine(engine)  # an unknown name is refused as --engine
    return scene_from_dict({**canonical_scene(scene), "engine": engine}, source="--engine")


def check_engine(scene: Scene, engine: str, ranks: int) -> Engine:
    """The engine, after checking (before anything is written) that it can run the scene."""
    eng = get_engine(engine)
    ranks = ranks_option(ranks)
    eng.check(scene, ranks)
    return eng


def run_scene(scene: Scene, run_dir: str | Path, engine: str | None = None, ranks: int = 1,
              overwrite: bool = False, wall_time_limit_s: float | None = None,
              hang_timeout_s: float | None = 600.0, show_progress: bool = True) -> dict[str, Any]:
    """Run ``scene`` into ``run_dir`` and return its summary (status 'finished') as written to ``summary.json``.

    ``engine`` overrides the scene's. Raises InputError before writing anything for bad input,
    EngineError if the engine failed (its ERROR line quoted) and RunInterrupted on a wall-time limit,
    a hang or a signal; in those cases the directory keeps the partial outputs and a summary saying so.
    An OSError (e.g. a full disk) is raised naming a path, after marking the run failed if at all possible.
    ``overwrite`` replaces only a run directory silowf marked (:func:`silowf.rundir.claim`).
    """
    scene = scene_for_engine(scene, engine)
    engine = scene.engine
    ranks = ranks_option(ranks)
    wall_time_limit_s = seconds_option("wall_time_limit_s", wall_time_limit_s)
    hang_timeout_s = seconds_option("hang_timeout_s", hang_timeout_s)
    eng = check_engine(scene, engine, ranks)
    run_dir = Path(run_dir)
    rundir.claim(run_dir, RunKind.RUN, scene_hash(scene), overwrite)
    summary = RunSummary.begin(run_dir / SUMMARY, engine=engine, engine_version=eng.version(scene),
                               scene_name=scene.name, scene_hash=scene_hash(scene), ranks=ranks,
                               host=platform.node(), pid=os.getpid(), started_unix=time.time())
    atomic.write_json(summary.path, summary.to_json(), reserve_bytes=rundir.SUMMARY_RESERVE_BYTES)
    try:
        atomic.write_text(run_dir / SCENE_COPY, yaml.safe_dump(canonical_scene(scene), sort_keys=False))
        res = eng.prepare(scene, run_dir, ranks)
        progress = RunProgress(atoms_per_grain=res.atoms_per_grain, grain_mass_kg=res.grains.mass_kg,
                               n_grains_total=res.grains.count, plan=cost.plan(scene))
        bar = ProgressBar(progress, enabled=show_progress)

        def on_line(line: str) -> None:
            if progress.feed(line):
                bar.update()

        result = eng.execute(run_dir, ranks, on_line, wall_time_limit_s, hang_timeout_s)
        bar.close()
        summary = summary.updated(wall_time_s=result.wall_time_s, cpu_time_s=result.cpu_time_s,
                                  engine_returncode=result.returncode)
        if result.reason != "exited":
            why = {"wall_time": f"wall-time limit of {wall_time_limit_s} s reached",
                   "hang": f"no engine output for {hang_timeout_s} s (hang)",
                   "signal": "stopped by a signal"}[result.reason]
            raise RunInterrupted(f"run interrupted: {why}; partial outputs kept in {run_dir}")
        if progress.errors or result.returncode != 0:
            line = progress.errors[0] if progress.errors else None
            msg = (f"{engine} failed: {line}" if line else
                   f"{engine} exited with status {result.returncode} without an ERROR line; see "
                   f"{run_dir / ENGINE_LOG}")
            raise EngineError(msg, engine_line=line)
        if "done" not in progress.events:
            raise EngineError(f"{engine} stopped before the discharge finished; see {run_dir / ENGINE_LOG}")
        summary = summary.updated(**postprocess(run_dir, res, progress))
        summary = summary.updated(RunStatus.FINISHED, finished_unix=time.time())
        atomic.write_json(summary.path, summary.to_json())
        _record_throughput(run_dir)
        return summary.to_json()
    except BaseException as e:  # noqa: BLE001 - any crash still marks the run
        # an OSError always names a path: the run directory if nothing more precise is known
        named = (OSError(e.errno, e.strerror or str(e), str(run_dir))
                 if isinstance(e, OSError) and e.filename is None else e)
        stopped = isinstance(e, (RunInterrupted, KeyboardInterrupt))
        summary = summary.updated(RunStatus.INTERRUPTED if stopped else RunStatus.FAILED,
                                  error=str(e) if isinstance(e, SilowfError) else f"{type(named).__name__}: {named}")
        try:
            atomic.rewrite_json(summary.path, summary.to_json())
        except OSError:
            pass  # the summary cannot be rewritten at all: it still says 'running', never 'finished'
        if named is not e:
            raise named from e
        raise


def _record_throughput(run_dir: Path) -> None:
    """Refine this host's throughput cache from the finished run (:func:`silowf.cost.record_run`); best-effort:
    the run is finished whatever happens here, so nothing it raises may fail it."""
    try:
        cost.record_run(run_dir)
    except Exception as e:  # noqa: BLE001 - a cache that cannot be refined never fails a finished run
        print(f"estimate: throughput cache not updated from {run_dir}: {type(e).__name__}: {e}", file=sys.stderr)


def postprocess(run_dir: Path, resolved: ResolvedRecord, progress: RunProgress) -> dict[str, Any]:
    """Parse dumps into HDF5, write discharge.csv; return the summary's measured values."""
    from . import discharge, io  # heavy imports only when a run has finished

    g, silo = resolved.grains, resolved.silo
    per = resolved.atoms_per_grain
    ts = io.read_timeseries(run_dir / DUMP_DIR / DUMP_FILES["timeseries"])
    inserted = int(round(ts["n_atoms"][0] / per)) if len(ts["n_atoms"]) else 0
    done = progress.events.get("done", {})
    left = int(done.get("atoms", ts["n_atoms"][-1] if len(ts["n_atoms"]) else 0)) // per
    discharged = int(round(float(ts["discharged_count"][-1]))) if len(ts["discharged_count"]) else 0

    out: dict[str, Any] = {"n_grains_inserted": inserted, "n_grains_discharged": discharged,
                           "n_grains_left": left}
    t_open = float(progress.events.get("settled", {}).get("time", "nan"))
    out["open_time_s"] = t_open
    out["end_time_s"] = float(done.get("time", "nan"))

    traj = None
    if any((run_dir / DUMP_DIR).glob("*.dump")):
        with atomic.naming(run_dir / TRAJECTORY):
            traj = io.convert_run(run_dir)
    # Settled bed: from the first trajectory frame (written when the orifice opens).
    phi, bed_height = None, None
    if traj is not None:
        tr = io.read_trajectory(traj)
        pos0 = tr["position"][0]
        present = tr["present"][0]
        R = silo.diameter_m / 2.0
        axes = tr["axis"][0][present] if g.shape == "rod" else None
        bed_height = discharge.settled_bed_height(pos0[present], g.length_m, R, axes=axes,
                                                  diameters=g.diameter_m)
        margin = min(g.length_m, bed_height / 4.0)  # away from wall, base and surface; shallow beds
        phi = discharge.packing_fraction_settled(pos0[present], np.full(int(present.sum()), g.volume_m3),
                                                 R, bed_height, margin)
        last = tr["position"][-1][tr["present"][-1]]
        # an arch: grains resting well inside the orifice (a grain lying across the rim is not one)
        inner = silo.orifice_diameter_m / 2 - 0.5 * g.length_m
        over_orifice = int(np.count_nonzero((np.hypot(last[:, 0], last[:, 1]) < inner)
                                            & (last[:, 2] < 2.0 * g.length_m) & (last[:, 2] > 0.0)))
    else:
        over_orifice = None
    stopped = "stopped" in progress.events
    out["clogged"] = bool(stopped and over_orifice)
    out["grains_over_orifice_at_end"] = over_orifice
    out["end_reason"] = ("empty" if left == 0 else
                         ("clogged" if out["clogged"] else "residual_heap") if stopped else "max_discharge_time")
    area = math.pi * silo.diameter_m ** 2 / 4.0
    total_mass = inserted * g.mass_kg
    if bed_height and bed_height > 0:
        m_Dsilo = total_mass * silo.diameter_m / bed_height
    else:
        m_Dsilo = resolved.m_Dsilo_estimate_kg
    W_Dsilo = m_Dsilo * resolved.gravity_m_per_s2
    sel = ts["time_s"] >= (t_open if math.isfinite(t_open) else 0.0)
    series = {k: v[sel] for k, v in ts.items()}
    if "basal_force" not in resolved.scene["measure"]:
        series["basal_force_N"] = np.full_like(series["time_s"], np.nan)  # not measured: not zero
    result = discharge.analyse(series, grain_mass=g.mass_kg, total_mass=total_mass, m_Dsilo=m_Dsilo,
                               W_Dsilo=W_Dsilo, t_open=t_open)
    with atomic.naming(run_dir / DISCHARGE_CSV):
        discharge.write_discharge_csv(result, run_dir / DISCHARGE_CSV)
    out.update(m_Dsilo_kg=m_Dsilo, W_Dsilo_N=W_Dsilo, packing_fraction_settled=phi,
               bed_height_settled_m=bed_height, fill_height_over_Dsilo=(bed_height or math.nan) / silo.diameter_m,
               bulk_density_settled_kg_m3=(total_mass / (area * bed_height)) if bed_height else None)
    out.update(result.scalars())
    return out
