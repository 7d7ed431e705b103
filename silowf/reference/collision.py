"""Head-on collision of a scene's grains in the reference engine: measured e_n and contact time.

The set-up of :func:`silowf.engines.liggghts.collision.measure_collision` (the LIGGGHTS deck) with the reference engine: two
grains approach each other along x at ``speed`` (m/s) each, rods end-on along their axes, from a gap of 0.05 d;
or one grain falls along −z onto the closed base plate; no gravity; dt = ``dt_fraction`` × the contact time
(grain–grain t_c, grain–wall √2 t_c). The contact parameters are those of a silo run of the scene
(:func:`silowf.engines.reference.run_parameters`), so this measures what ``silowf run`` uses, and
:func:`silowf.engines.collision.collision_result` reads the probe grain's velocity trace as it does for LIGGGHTS.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..engines.collision import CollisionResult, collision_result
from ..engines.reference import run_parameters
from ..scene import Scene
from .engine import ReferenceEngine
from .params import SiloGeometry

__all__ = ["measure_collision_reference"]


def measure_collision_reference(scene: Scene, wall: bool, speed: float = 0.1,
                                dt_fraction: float = 0.002) -> CollisionResult:
    """e_n and contact time (s) of a centre-directed impact at ``speed`` (m/s) in the reference engine."""
    p, _ = run_parameters(scene)
    t_c = p.t_c * (math.sqrt(2.0) if wall else 1.0)
    p = dataclasses.replace(p, g=0.0, dt=dt_fraction * t_c)
    gap = 0.05 * p.d
    if wall:
        x, axes, v = [[0.0, 0.0, p.L / 2 + gap]], [[0.0, 0.0, 1.0]], [[0.0, 0.0, -speed]]
        geometry, probe = SiloGeometry(cylinder=False, removal=False), (0, 2)
    else:
        x = [[-(p.L / 2 + gap / 2), 0.0, 0.0], [p.L / 2 + gap / 2, 0.0, 0.0]]
        axes, v = [[1.0, 0.0, 0.0]] * 2, [[speed, 0.0, 0.0], [-speed, 0.0, 0.0]]
        geometry, probe = SiloGeometry.free_space(), (1, 0)
    eng = ReferenceEngine(p, x, axes, v, geometry=geometry)
    travel = gap / (speed * (1 if wall else 2))
    steps = int(math.ceil((travel + 2.0 * t_c) / p.dt))
    t, vp = np.empty(steps + 1), np.empty(steps + 1)
    t[0], vp[0] = 0.0, v[probe[0]][probe[1]]
    for k in range(1, steps + 1):
        eng.step(1)
        t[k], vp[k] = eng.time, eng.velocities[probe]
    return collision_result(scene, t, vp, speed, wall)
