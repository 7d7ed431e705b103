"""Scene → LIGGGHTS deck: builds the template context from the validated scene and renders it.

Only numbers computed here and fixed identifiers in ``templates/`` reach the deck; no string from the
scene does (LIGGGHTS has a ``shell`` command). A deck directory is self-contained:
``cd DIR && liggghts -in in.silo`` runs it and writes ``dumps/`` beside it. ``silowf render`` goes through
the scene's engine (:func:`render_inputs`), so every engine writes its own input (LAMMPS its ``in.silo``,
the reference engine its ``scene.resolved.json``). File names come from :mod:`silowf.rundir`.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jinja2

from . import __version__, rundir
from .geometry import write_silo_meshes
# DECK_NAME, MESH_DIR, DUMP_DIR, RESOLVED_NAME: still importable from here, as before silowf.rundir
from .rundir import COLUMNS_NAME, DECK_NAME, DUMP_DIR, DUMP_FILES, MESH_DIR, MESH_FILES, RESOLVED_NAME, RunKind
from .physics import rod_inertia
from .resolved import ResolvedRecord
from .scene import Scene, resolve, scene_hash, canonical_scene

#: Columns of the local dumps, in the order LIGGGHTS writes them (fixed by its code, not by keyword
#: order: pos, vel, id, force, …, contactPoint, ms_id — see shared notes/engines.md).
#: One ``compute multisphere property P`` per property (a compute with several gives no local array).
BODY_PROPERTIES = {"id_multisphere": ["id"], "xcm": ["x", "y", "z"], "vcm": ["vx", "vy", "vz"],
                   "omega": ["omegax", "omegay", "omegaz"], "quat": ["qw", "qx", "qy", "qz"],
                   "masstotal": ["mass"], "ex_space": ["ax", "ay", "az"]}
BODY_COLUMNS = [c for cols in BODY_PROPERTIES.values() for c in cols]
CONTACT_COLUMNS = ["x_i", "y_i", "z_i", "x_j", "y_j", "z_j", "id_i", "id_j", "periodic",
                   "fx", "fy", "fz", "cx", "cy", "cz"]
CONTACT_COLUMNS_MS = CONTACT_COLUMNS + ["body_i", "body_j"]
#: compute wall/gran/local with ``pos id force``: contact point, grain centre, mesh, triangle, grain id,
#: force on the grain.
WALL_CONTACT_COLUMNS = ["cx", "cy", "cz", "x_i", "y_i", "z_i", "mesh", "triangle", "id_i", "fx", "fy", "fz"]


def templates_dir() -> Path:
    """The ``templates/`` directory (the source tree's, else the installed package's; see silowf.resources)."""
    from .resources import templates_dir as _templates_dir
    return _templates_dir()


def _environment() -> jinja2.Environment:
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(templates_dir())),
                             undefined=jinja2.StrictUndefined, autoescape=False,
                             keep_trailing_newline=True)
    env.finalize = _finalize
    return env


def _finalize(value: Any) -> Any:
    """Every value that reaches a deck is a number, a bool or a string we built ourselves."""
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"non-finite number {value!r} would reach the deck")
        return repr(value)
    return value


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


@dataclass(frozen=True)
class DeckPlan:
    """What a rendered deck contains, for the runner and the parser."""

    directory: Path
    deck: Path
    resolved: ResolvedRecord
    context: dict[str, Any]


def deck_context(scene: Scene, ranks: int = 1) -> dict[str, Any]:
    """Template context: numbers (SI) and flags derived from the scene."""
    res = resolve(scene)
    g, c, t, s = res.grains, res.contact, res.time, res.silo
    d, L, dt = g.diameter_m, g.length_m, t.dt_s
    R, Ro = s.diameter_m / 2.0, s.orifice_diameter_m / 2.0
    multisphere = g.shape == "rod" and g.representation == "multisphere"
    superquadric = g.shape == "rod" and g.representation == "superquadric"
    if g.shape == "rod" and not (multisphere or superquadric):
        raise ValueError(f"grains.representation: LIGGGHTS decks support 'multisphere' and 'superquadric' rods "
                         f"(got {g.representation!r})")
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
    friction_on = c.friction > 0 or c.wall_friction > 0
    tangential = "tangential history" if friction_on else "tangential no_history"
    ctx: dict[str, Any] = {
        "silowf_version": __version__,
        "scene_hash": scene_hash(scene),
        "measure": list(scene.measure),
        "multisphere": multisphere,
        "superquadric": superquadric,
        "proc_grid": f"{int(ranks)} 1 1",
        "box": {"xlo": -R - margin, "xhi": xhi, "ylo": -R - margin, "yhi": R + margin,
                "zlo": zlo, "zhi": s.height_m + L},
        "neighbor_skin": 0.3 * d if not multisphere else 0.3 * d,
        "dt": dt,
        "gravity": res.gravity_m_per_s2,
        "restitution": c.restitution,
        "kn": c.kn_N_per_m, "kt": c.kt_N_per_m,
        "gamman_gg": c.gamman_grain_grain_per_s, "gamman_gw": c.gamman_grain_wall_per_s,
        "mu": c.friction, "mu_w": c.wall_friction,
        "friction_on": friction_on,
        "contact_model": f"model hooke/stiffness {tangential}" + (" surface superquadric" if superquadric else ""),
        "silo_radius": R,
        "mesh": {k: f"{MESH_DIR}/{v}" for k, v in MESH_FILES.items()},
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
        "files": {k: f"{DUMP_DIR}/{v}" for k, v in DUMP_FILES.items()},
        "body_properties": list(BODY_PROPERTIES),
        "body_columns": " ".join(f"c_body_{p}" if len(cols) == 1 else
                                 " ".join(f"c_body_{p}[{k}]" for k in range(1, len(cols) + 1))
                                 for p, cols in BODY_PROPERTIES.items()),
        "contact_columns": " ".join(f"c_contacts[{k}]" for k in range(
            1, len(CONTACT_COLUMNS_MS if multisphere else CONTACT_COLUMNS) + 1)),
        "wall_contact_columns": " ".join(f"c_wall_contacts[{k}]"
                                         for k in range(1, len(WALL_CONTACT_COLUMNS) + 1)),
        "counter_z": counter_z,
        "orifice_radius": Ro,
    }
    if multisphere:
        n = g.spheres_per_rod
        half = (L - d) / 2.0
        xs = [(-half + 2.0 * half * k / (n - 1)) for k in range(n)]
        ctx["n_spheres"] = n
        ctx["sphere_list"] = " ".join(f"{x!r} 0.0 0.0 {d / 2.0!r}" for x in xs)
        i_ax, i_perp = rod_inertia(d, L, g.density_kg_m3)
        ctx["inertia"] = f"{i_ax!r} 0.0 0.0 {i_perp!r} 0.0 {i_perp!r}"
    if superquadric:
        from .superquadric import deck_keys
        ctx.update(deck_keys(d, L, g.density_kg_m3))
    return ctx


def render_deck(scene: Scene, directory: str | Path, ranks: int = 1) -> DeckPlan:
    """Write ``in.silo``, ``meshes/*.stl``, ``scene.resolved.json`` and ``dumps/columns.json``."""
    directory = Path(directory)
    ctx = deck_context(scene, ranks=ranks)
    res = resolve(scene)
    text = _environment().get_template("liggghts/deck.in.j2").render(**ctx)
    directory.mkdir(parents=True, exist_ok=True)
    write_silo_meshes(directory / MESH_DIR, ctx["silo_radius"], ctx["orifice_radius"], ctx["counter_z"],
                      res.grains.diameter_m)
    (directory / DUMP_DIR).mkdir(exist_ok=True)
    columns = {"bodies": BODY_COLUMNS,
               "contacts": CONTACT_COLUMNS_MS if ctx["multisphere"] else CONTACT_COLUMNS,
               "wall_contacts": WALL_CONTACT_COLUMNS}
    (directory / DUMP_DIR / COLUMNS_NAME).write_text(json.dumps(columns, indent=1) + "\n")
    resolved = resolved_record(scene, {"dt_s": ctx["dt"], "chunk_steps": ctx["chunk_steps"],
                                       "ts_every": ctx["ts_every"], "dump_every": ctx["dump_every"],
                                       "counter_z_m": ctx["counter_z"], "engine_seeds": ctx["seeds"],
                                       "ranks": ranks, **({"superquadric": ctx["sq_summary"]}
                                                          if ctx["superquadric"] else {})},
                               # one atom per superquadric rod (the runner counts grains as atoms / this)
                               atoms_per_grain=1 if ctx["superquadric"] else None)
    (directory / RESOLVED_NAME).write_text(json.dumps(resolved.to_json_dict(), indent=1) + "\n")
    deck = directory / DECK_NAME
    deck.write_text(text)
    return DeckPlan(directory=directory, deck=deck, resolved=resolved, context=ctx)


def render_inputs(scene: Scene, directory: str | Path, ranks: int = 1, overwrite: bool = False) -> ResolvedRecord:
    """``silowf render``: the scene's engine writes its input into a fresh, marked deck folder.

    The engine first checks that it can run the scene as asked (InputError, nothing written); the folder
    is claimed as :func:`silowf.rundir.claim` does (``overwrite`` replaces only a folder silowf marked).
    Returns the resolved scene (``scene.resolved.json``).
    """
    from .runner import check_engine

    eng = check_engine(scene, scene.engine, ranks)
    rundir.claim(directory, RunKind.DECK, scene_hash(scene), overwrite)
    return eng.prepare(scene, Path(directory), ranks)
