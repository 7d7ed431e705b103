"""Helpers shared by the superquadric tests (no __init__.py: imported through conftest's sys.path)."""

from __future__ import annotations

import math
import re
import subprocess
from pathlib import Path

import numpy as np

from silowf.collision import CollisionResult, render_collision
from silowf.engines import liggghts
from silowf.errors import EngineError
from silowf.scene import Scene, load_scene, resolve, scene_from_dict
from silowf.superquadric import QUAT_ALONG_X, QUAT_ALONG_Z

ROOT = Path(__file__).resolve().parents[2]


def superquadric_scene(name: str = "ci-rods", **grains):
    """A shipped scene with its rods switched to superquadrics (grain keys overridable)."""
    data = load_scene(ROOT / "campaigns" / "scenes" / f"{name}.yaml").model_dump(mode="json")
    data["grains"]["representation"] = "superquadric"
    data["grains"].update(grains)
    return scene_from_dict(data)


ORIENT_RE = re.compile(r"(distributiontemplate dist vel constant \S+ \S+ \S+)( orientation constant [^ ]+ [^ ]+ [^ ]+ [^ ]+)?")


def _q(q) -> str:
    return " ".join(repr(float(c)) for c in q)


def render_collision_superquadric(scene: Scene, directory: Path, wall: bool, **kw) -> Path:
    """collision.in for a superquadric scene.

    ``templates/liggghts/collision.in.j2`` hard-codes ``atom_style sphere`` and sets orientations only for
    multisphere grains (it is not among the files issue #10 may touch); until it does (see
    docs/superquadric.md, 'collision deck'), the rendered deck is adjusted here: the superquadric atom
    style, and the orientation that lays the rod (local z) along the approach direction.
    """
    deck = render_collision(scene, directory, wall, **kw)
    text = deck.read_text()
    if "atom_style      superquadric" not in text:
        text = text.replace("atom_style      sphere", "atom_style      superquadric", 1)
        q = _q(QUAT_ALONG_Z if wall else QUAT_ALONG_X)
        text = ORIENT_RE.sub(lambda m: f"{m.group(1)} orientation constant {q}", text)
    deck.write_text(text)
    return deck


def measure_collision_superquadric(scene: Scene, directory: Path, wall: bool, binary: str,
                                   speed: float = 0.1, dt_fraction: float = 0.002) -> CollisionResult:
    """As silowf.collision.measure_collision, on the superquadric binary."""
    deck = render_collision_superquadric(scene, directory, wall, speed=speed, dt_fraction=dt_fraction)
    proc = subprocess.run(liggghts.command(deck, binary=binary), cwd=directory, capture_output=True, text=True,
                          errors="replace", stdin=subprocess.DEVNULL, timeout=600)
    errors = [ln for ln in proc.stdout.splitlines() if ln.startswith("ERROR")]
    if proc.returncode != 0 or errors:
        raise EngineError(f"LIGGGHTS failed: {errors[0] if errors else proc.returncode}")
    data = np.loadtxt(directory / "collision.txt", comments="#", ndmin=2)
    t, v = data[:, 0], data[:, 1]
    idx = np.flatnonzero(np.abs(np.diff(v)) > 1e-9 * speed)
    if idx.size == 0:
        raise EngineError("collision: the grains never touched")
    dt = float(np.median(np.diff(t)))
    res = resolve(scene)
    t_c = res["time"]["contact_time_s"] * (math.sqrt(2.0) if wall else 1.0)
    return CollisionResult(restitution=float(-v[idx[-1] + 1] / v[idx[0]]),
                           contact_time_s=float((idx[-1] - idx[0] + 1) * dt),
                           target_restitution=scene.contact.restitution, target_contact_time_s=t_c)
