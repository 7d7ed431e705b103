"""The head-on collision measurement's result, read from the probe grain's velocity trace the same way for
every engine (:mod:`silowf.engines.liggghts.collision`, :mod:`silowf.engines.lammps.collision`,
:mod:`silowf.reference.collision`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import EngineError
from ..scene import Scene, resolve


@dataclass(frozen=True)
class CollisionResult:
    """Measured restitution and contact time (s) against the model's targets."""

    restitution: float
    contact_time_s: float
    target_restitution: float
    target_contact_time_s: float


def collision_result(scene: Scene, t: np.ndarray, v: np.ndarray, speed: float, wall: bool) -> CollisionResult:
    """e_n and contact time from the probe grain's velocity trace (any engine).

    The contact lasts while the velocity changes; e_n = −v_after / v_before. Targets: t_c (m_eff = m/2)
    grain–grain, √2 t_c (m_eff = m) against a wall.
    """
    idx = np.flatnonzero(np.abs(np.diff(v)) > 1e-9 * speed)
    if idx.size == 0:
        raise EngineError("collision: the grains never touched")
    dt = float(np.median(np.diff(t)))
    duration = (idx[-1] - idx[0] + 1) * dt
    v_before, v_after = v[idx[0]], v[idx[-1] + 1]
    t_c = resolve(scene).time.contact_time_s * (math.sqrt(2.0) if wall else 1.0)
    return CollisionResult(restitution=float(-v_after / v_before), contact_time_s=float(duration),
                           target_restitution=scene.contact.restitution, target_contact_time_s=t_c)
