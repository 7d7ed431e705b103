"""The engine-neutral plan of a silo run, shared by the engine packages: the counting plane, the box, the
insertion region, the plug's opening moves, the phase chunks, the engines' random seeds and the resolved
record (``scene.resolved.json``). Numbers in SI units (m, s, kg, N/m, 1/s); engine syntax is added by
each engine's own deck module (:mod:`silowf.engines.liggghts.deck`, :mod:`silowf.engines.lammps.deck`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from .. import __version__
from ..resolved import ResolvedRecord
from ..scene import Scene, canonical_scene, resolve, scene_hash


def _is_prime(n: int) -> bool:
    if n < 2 or n % 2 == 0:
        return n == 2
    return all(n % k for k in range(3, int(n ** 0.5) + 1, 2))


def engine_seeds(seed: int, count: int = 3) -> list[int]:
    """Distinct primes > 10000 (LIGGGHTS' requirement) derived deterministically from the scene seed."""
    out: list[int] = []
    for i in range(count):
        n = 10007 + (seed * 7919 + i * 1000003) % 90_000_000
        while not _is_prime(n) or n in out:
            n += 1
        out.append(n)
    return out


def counter_height(length: float, orifice_radius: float) -> float:
    """z (m) of the counting plane below the orifice: grains crossing it are discharged."""
    return -max(2.0 * length, orifice_radius)


def resolved_record(scene: Scene, deck: dict[str, Any], *, representation: str | None = None,
                    atoms_per_grain: int | None = None) -> ResolvedRecord:
    """Content of ``scene.resolved.json``: the canonical scene, its hash, derived values, engine extras;
    ``representation`` (the engine's own for the scene's) and ``atoms_per_grain`` (in the dumps) default to
    the derived scene's (its representation; its spheres per rod)."""
    res = resolve(scene)
    if representation is not None:
        res = dataclasses.replace(res, grains=dataclasses.replace(res.grains, representation=representation))
    return ResolvedRecord.of(res, scene=canonical_scene(scene), scene_hash=scene_hash(scene), deck=deck,
                             atoms_per_grain=res.grains.spheres_per_rod if atoms_per_grain is None else atoms_per_grain)


def silo_context(scene: Scene, ranks: int = 1) -> dict[str, Any]:
    """Numbers (SI) and flags of a silo run that every engine's input uses (template context)."""
    res = resolve(scene)
    g, c, t, s = res.grains, res.contact, res.time, res.silo
    d, L, dt = g.diameter_m, g.length_m, t.dt_s
    R, Ro = s.diameter_m / 2.0, s.orifice_diameter_m / 2.0
    counter_z = counter_height(L, Ro)
    zlo = counter_z - 2.0 * L
    margin = 3.0 * d
    # Opening: the plug (radius Ro) drops below the counter disk, then slides to x = R + Ro + 3d,
    # outside the counter disk (radius R + 2d) and the falling stream; the box is widened in +x for it.
    plug_speed = 4.0  # m/s: a released grain needs ~65 ms to fall 3 L = 21 mm; the plug needs 5 ms
    plug_drop = abs(counter_z) + L
    plug_shift = R + Ro + 3.0 * d
    xhi = plug_shift + Ro + 2.0 * d
    chunk_time = max(50 * dt, min(0.005, scene.time.clog_time / 4.0))
    chunk_steps = max(1, round(chunk_time / dt))
    chunk_time = chunk_steps * dt
    return {
        "silowf_version": __version__,
        "scene_hash": scene_hash(scene),
        "measure": list(scene.measure),
        "multisphere": g.shape == "rod" and g.representation == "multisphere",
        "proc_grid": f"{int(ranks)} 1 1",
        "box": {"xlo": -R - margin, "xhi": xhi, "ylo": -R - margin, "yhi": R + margin,
                "zlo": zlo, "zhi": s.height_m + L},
        "neighbor_skin": 0.3 * d,
        "dt": dt,
        "gravity": res.gravity_m_per_s2,
        "restitution": c.restitution,
        "kn": c.kn_N_per_m, "kt": c.kt_N_per_m,
        "gamman_gg": c.gamman_grain_grain_per_s, "gamman_gw": c.gamman_grain_wall_per_s,
        "mu": c.friction, "mu_w": c.wall_friction,
        "silo_radius": R,
        "seeds": engine_seeds(scene.seed),
        "density": g.density_kg_m3,
        "radius": d / 2.0,
        "length": L,
        "mass": g.mass_kg,
        "n_grains": g.count,
        "insert": {"radius": R - max(L / 2.0, d) - 0.05 * d, "zlo": 0.5 * L + 0.5 * d,
                   "zhi": 0.5 * L + 0.5 * d + g.insert_height_m},
        "settle_ke": scene.time.settle_ke_per_grain * g.mass_kg * res.gravity_m_per_s2 * d,
        "settle_ke_total": scene.time.settle_ke_per_grain * g.mass_kg * res.gravity_m_per_s2 * d
        * g.count,
        "chunk_steps": chunk_steps,
        "settle_chunks": max(1, math.ceil(scene.time.max_settle_time / chunk_time)),
        "max_settle_steps": max(1, math.ceil(scene.time.max_settle_time / chunk_time)) * chunk_steps,
        "discharge_chunks": max(1, math.ceil(scene.time.max_discharge_time / chunk_time)),
        "clog_chunks": max(1, math.ceil(scene.time.clog_time / chunk_time)),
        "clog_time": scene.time.clog_time,
        "plug_speed": plug_speed,
        "open_steps_down": max(1, math.ceil(plug_drop / (plug_speed * dt))),
        "open_steps_side": max(1, math.ceil(plug_shift / (plug_speed * dt))),
        "ts_every": max(1, round(scene.time.timeseries_interval / dt)),
        "dump_every": max(1, round(scene.time.dump_interval / dt)),
        "thermo_every": chunk_steps,
        "counter_z": counter_z,
        "orifice_radius": Ro,
    }
