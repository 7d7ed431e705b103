"""Physics driver of a silo run with the reference engine: fill -> settle -> open -> discharge.

The caller (silowf's runner) writes files from the frames passed to `callback`; nothing is written here.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from .engine import ReferenceEngine
from .fill import random_fill
from .params import RefParams, SiloGeometry

__all__ = ["run_silo"]


def _frame(eng: ReferenceEngine, phase: str) -> dict:
    return {
        "time": eng.time,
        "phase": phase,
        "ids": eng.ids,
        "positions": eng.positions,
        "velocities": eng.velocities,
        "axes": eng.axes,
        "quaternions": eng.quaternions,
        "angular_velocities": eng.angular_velocities,
        "n_discharged": eng.n_removed,
        "discharged_mass": eng.discharged_mass,
        "basal_force": eng.basal_force(),
        "basal_force_components": eng.basal_force_components(),
        "kinetic_energy": eng.kinetic_energy(),
        "n_grains": eng.n,
        "engine": eng,
    }


def run_silo(
    params: RefParams,
    geometry: SiloGeometry,
    n_grains: int,
    seed: int = 0,
    settle_ke_threshold: float = 1e-6,
    max_time: float = 10.0,
    output_every: float = 0.01,
    callback: Callable[[dict], None] | None = None,
    *,
    max_settle_time: float | None = None,
    max_discharge_time: float | None = None,
    stall_time: float | None = 0.5,
    fill_kwargs: dict | None = None,
    threads: int | None = None,
    initial_state: tuple | None = None,
) -> dict:
    """Fill the silo (random non-overlapping rods, random orientations, seeded), let them fall and
    settle with the plug in place, remove the plug and discharge.

    settle_ke_threshold: settling ends when the kinetic energy per grain is below
      settle_ke_threshold * m g d (checked every output_every of simulated time), or at
      max_settle_time (default max_time / 2).
    Discharge ends when no grain is left, at max_time (total simulated time) or max_discharge_time after
      the opening (as the decks' time.max_discharge_time), or when no grain has left for stall_time seconds
      (a clog; None disables).
    callback(frame): frame dict with time, phase ("fill" | "settle" | "discharge"), ids, positions,
      velocities, axes, quaternions, angular_velocities (space frame), n_discharged, discharged_mass,
      basal_force (N, downward load on plate + plug), basal_force_components, kinetic_energy, n_grains, engine (the
      ReferenceEngine itself, e.g. for engine.contacts()).
      Called once for "fill" (t = 0), every output_every during settle and discharge, and at the end.
    initial_state: optional (positions, axes) instead of the random fill.
    Returns a summary dict (t_open, t_end, n_discharged, discharged_mass, clogged, reason).
    """
    cb = callback or (lambda f: None)
    if initial_state is None:
        X, A = random_fill(n_grains, params.d, params.L, geometry.R_silo, seed=seed, **(fill_kwargs or {}))
    else:
        X, A = (np.asarray(a, dtype=float) for a in initial_state)
    geo = dataclasses.replace(geometry, plug=True)
    eng = ReferenceEngine(params, X, A, geometry=geo, threads=threads)
    cb(_frame(eng, "fill"))
    nout = max(1, int(round(output_every / params.dt)))
    m = params.mass
    ke_lim = settle_ke_threshold * m * params.g * params.d
    t_settle_max = max_time / 2 if max_settle_time is None else max_settle_time
    # settle
    while True:
        eng.step(nout)
        cb(_frame(eng, "settle"))
        if eng.n == 0 or eng.kinetic_energy() / eng.n < ke_lim or eng.time >= t_settle_max:
            break
    t_open = eng.time
    eng.remove_plug()
    last_n, last_change = eng.n_removed, eng.time
    reason = "max_time"
    t_stop = max_time if max_discharge_time is None else min(max_time, t_open + max_discharge_time)
    while eng.time < t_stop:
        eng.step(nout)
        if eng.n_removed != last_n:
            last_n, last_change = eng.n_removed, eng.time
        cb(_frame(eng, "discharge"))
        if eng.n == 0:
            reason = "empty"
            break
        if stall_time is not None and eng.time - last_change > stall_time:
            reason = "clogged"
            break
    return {
        "t_open": t_open,
        "t_end": eng.time,
        "n_discharged": eng.n_removed,
        "discharged_mass": eng.discharged_mass,
        "clogged": reason == "clogged",
        "reason": reason,
        "engine": eng,
    }
