"""Head-on (and oblique) collisions with LAMMPS: the counterpart of :mod:`silowf.engines.liggghts.collision` for this engine."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

from ...rundir import LAMMPS_PLAN
from .deck import child_plan, input_context
from .runtime import CHILD_MODULE, child_env


COLLISION_TARGETS = ("grain–grain", "grain–wall", "sphere–rim")


def render_collision(scene, directory: str | Path, target: str = "grain–grain", speed: float = 0.1,
                     dt_fraction: float = 0.002, incidence_deg: float = 0.0) -> Path:
    """Write ``collision.in`` (+ ``lammps_plan.json``, ``rod.mol``) into ``directory``.

    ``grain–grain``: two grains approach along x (rods end-on, along their axes); ``grain–wall``: a grain
    falls along −z onto the base plate's region wall (a rod end-on); ``sphere–rim``: a sphere hits the
    orifice rim head-on (45° below the plate's plane, along the rim's normal), through the rim callback.
    ``incidence_deg`` (sphere on plate or rim only) tilts the approach from the normal towards a tangent
    (plate: x; rim: along the rim, y) to exercise friction; ``collision.txt`` then also has the tangential
    velocity and the angular velocity about n × t.
    """
    from ...scene import resolve
    from ..deck_env import environment

    if target not in COLLISION_TARGETS:
        raise ValueError(f"target must be one of {COLLISION_TARGETS}")
    directory = Path(directory)
    res = resolve(scene)
    ctx = input_context(scene)
    g = res.grains
    d, L = g.diameter_m, g.length_m
    if target == "sphere–rim" and ctx["multisphere"]:
        raise ValueError("the rim collision is for spheres")
    wallish = target != "grain–grain"
    t_c = res.time.contact_time_s * (math.sqrt(2.0) if wallish else 1.0)
    ctx["dt"] = dt_fraction * t_c
    ctx["target"] = target
    gap = 0.05 * d
    span = 3.0 * L + ctx["orifice_radius"]
    ctx["box"] = {"xlo": -span, "xhi": span, "ylo": -span, "yhi": span, "zlo": -span, "zhi": span}
    th = math.radians(incidence_deg)
    if incidence_deg and (target == "grain–grain" or ctx["multisphere"]):
        raise ValueError("oblique collisions are for a sphere on the plate or the rim")
    vn_, vt_ = speed * math.cos(th), speed * math.sin(th)
    shift = gap * math.tan(th)
    if target == "grain–wall":
        ctx["collision_grains"] = [dict(x=-shift, y=0.0, z=L / 2 + gap, vx=vt_, vy=0.0, vz=-vn_, angle=-90.0)]
        ctx["probe_velocity"] = "vz[1]"
        ctx["probe_tangential"] = "vx[1]"
        ctx["probe_spin"] = "c_sy"
    elif target == "sphere–rim":
        Ro, a = ctx["orifice_radius"], d / 2.0
        c = math.sqrt(0.5)
        r0 = a + gap  # centre distance from the rim point along n = (−c, 0, c)
        ctx["collision_grains"] = [dict(x=Ro - c * r0, y=-shift, z=c * r0, vx=c * vn_, vy=vt_, vz=-c * vn_,
                                        angle=0.0)]
        ctx["probe_velocity"] = f"-{c!r}*vx[1]+{c!r}*vz[1]"
        ctx["probe_tangential"] = "vy[1]"
        ctx["probe_spin"] = f"-{c!r}*c_sx-{c!r}*c_sz"
    else:
        ctx["collision_grains"] = [
            dict(x=-(L / 2 + gap / 2), y=0.0, z=0.0, vx=speed, vy=0.0, vz=0.0, angle=0.0),
            dict(x=L / 2 + gap / 2, y=0.0, z=0.0, vx=-speed, vy=0.0, vz=0.0, angle=0.0)]
        ctx["probe_velocity"] = "vx[1]"
        ctx["probe_tangential"] = "vy[1]"
        ctx["probe_spin"] = "c_sz"
    travel = gap / (speed * math.cos(th) * (2 if target == "grain–grain" else 1))
    ctx["steps"] = int(math.ceil((travel + 2.0 * t_c) / ctx["dt"]))
    directory.mkdir(parents=True, exist_ok=True)
    env = environment()
    if ctx["multisphere"]:
        (directory / ctx["files"]["molecule"]).write_text(env.get_template("lammps/rod.mol.j2").render(**ctx))
    deck = directory / "collision.in"
    deck.write_text(env.get_template("lammps/collision.in.j2").render(**ctx))
    plan = child_plan(ctx, res)
    plan["rim"]["dt"] = ctx["dt"]
    plan.update(input=deck.name, rim_on=target == "sphere–rim")
    (directory / LAMMPS_PLAN).write_text(json.dumps(plan, indent=1) + "\n")
    return deck


def run_collision(scene, directory: str | Path, target: str = "grain–grain", speed: float = 0.1,
                  dt_fraction: float = 0.002, incidence_deg: float = 0.0) -> np.ndarray:
    """Render and run a collision input; returns the rows of ``collision.txt``:
    time, normal velocity, tangential velocity, angular velocity about n × t (of grain 1)."""
    from ...errors import EngineError

    directory = Path(directory)
    render_collision(scene, directory, target, speed, dt_fraction, incidence_deg)
    argv = [sys.executable, "-u", "-m", CHILD_MODULE, "--collision", str(directory.resolve())]
    proc = subprocess.run(argv, cwd=directory, capture_output=True, text=True, errors="replace",
                          stdin=subprocess.DEVNULL, timeout=600, env=child_env())
    errors = [ln for ln in proc.stdout.splitlines() if ln.startswith("ERROR")]
    if proc.returncode != 0 or errors:
        raise EngineError(f"LAMMPS failed: {errors[0] if errors else proc.returncode} {proc.stderr[-500:]}",
                          errors[0] if errors else None)
    return np.loadtxt(directory / "collision.txt", comments="#", ndmin=2)


def measure_collision(scene, directory: str | Path, target: str = "grain–grain", speed: float = 0.1,
                      dt_fraction: float = 0.002):
    """Run the collision input with LAMMPS (child process) and measure e_n and the contact time.

    Targets for the contact time: t_c (m_eff = m/2) grain–grain, √2 t_c (m_eff = m) against a wall or the
    rim. Returns :class:`silowf.engines.collision.CollisionResult`.
    """
    from ..collision import collision_result

    data = run_collision(scene, directory, target, speed, dt_fraction)
    return collision_result(scene, data[:, 0], data[:, 1], speed, wall=target != "grain–grain")
