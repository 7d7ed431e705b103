"""Head-on collision with a scene's contact model, run by LIGGGHTS: measured e_n and contact time.

Two grains approach each other along x (rods end-on, along their axes), or one grain hits the base-plate
mesh along −z; no gravity. The deck shares its contact block with the silo deck, so this measures what
the silo runs use. The contact time is the time during which the probe grain's velocity changes.
"""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import numpy as np

from ...errors import EngineError
from ...rundir import MESH_FILES
from ...scene import Scene, resolve
from ..collision import CollisionResult, collision_result
from ..deck_env import environment
from ..silo_plan import engine_seeds
from . import runtime
from .deck import deck_context
from .geometry import annulus_triangles, write_stl
from .superquadric import QUAT_ALONG_X, QUAT_ALONG_Z


def render_collision(scene: Scene, directory: Path, wall: bool, speed: float = 0.1,
                     dt_fraction: float = 0.002) -> Path:
    """Write ``collision.in`` (and the plate mesh for ``wall``) into ``directory``."""
    res = resolve(scene)
    ctx = deck_context(scene)
    g = res.grains
    d, L = g.diameter_m, g.length_m
    t_c = res.time.contact_time_s if not wall else res.time.contact_time_s * math.sqrt(2.0)
    ctx["dt"] = dt_fraction * t_c
    gap = 0.05 * d
    tiny = 1e-3 * d
    span = 3.0 * L
    ctx["box"] = {"xlo": -span, "xhi": span, "ylo": -span, "yhi": span, "zlo": -span, "zhi": span}
    ctx["wall"] = wall
    # orientation putting the rod axis along the approach direction: multisphere templates lie along x,
    # superquadrics along their local z
    if ctx["superquadric"]:
        along_z, along_x = (" ".join(repr(float(c)) for c in q) for q in (QUAT_ALONG_Z, QUAT_ALONG_X))
    else:
        along_z, along_x = "0.7071067811865476 0.0 -0.7071067811865476 0.0", "1.0 0.0 0.0 0.0"
    directory.mkdir(parents=True, exist_ok=True)
    if wall:
        ctx["collision_grains"] = [dict(x=0.0, y=0.0, z=L / 2 + gap, r=tiny, vx=0.0, vy=0.0, vz=-speed,
                                        quat=along_z)]
        ctx["probe_velocity"] = "vz[1]"
        ctx["mesh"] = {"plate": MESH_FILES["plate"]}
        write_stl(directory / MESH_FILES["plate"], annulus_triangles(0.0, 2.0 * L, 0.0, 48), "plate")
    else:
        ctx["collision_grains"] = [
            dict(x=-(L / 2 + gap / 2), y=0.0, z=0.0, r=tiny, vx=speed, vy=0.0, vz=0.0, quat=along_x),
            dict(x=L / 2 + gap / 2, y=0.0, z=0.0, r=tiny, vx=-speed, vy=0.0, vz=0.0, quat=along_x)]
        ctx["probe_velocity"] = "vx[1]"
    travel = gap / (speed * (1 if wall else 2))
    ctx["steps"] = int(math.ceil((travel + 2.0 * t_c) / ctx["dt"]))
    ctx["seeds"] = engine_seeds(scene.seed, 5)
    deck = directory / "collision.in"
    deck.write_text(environment().get_template("liggghts/collision.in.j2").render(**ctx))
    return deck


def measure_collision(scene: Scene, directory: Path, wall: bool, speed: float = 0.1,
                      dt_fraction: float = 0.002) -> CollisionResult:
    """Run the collision deck with LIGGGHTS and measure e_n and t_c (grain–wall target: m_eff = m)."""
    deck = render_collision(scene, directory, wall, speed, dt_fraction)
    binary = runtime.find_binary(scene.grains.representation if scene.grains.shape == "rod" else None)
    proc = subprocess.run(runtime.command(deck, binary=binary), cwd=directory, capture_output=True, text=True, errors="replace",
                          stdin=subprocess.DEVNULL, timeout=600)
    errors = [ln for ln in proc.stdout.splitlines() if ln.startswith("ERROR")]
    if proc.returncode != 0 or errors:
        raise EngineError(f"LIGGGHTS failed: {errors[0] if errors else proc.returncode}",
                          errors[0] if errors else None)
    data = np.loadtxt(directory / "collision.txt", comments="#", ndmin=2)
    return collision_result(scene, data[:, 0], data[:, 1], speed, wall)
