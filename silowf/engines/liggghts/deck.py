"""Scene → LIGGGHTS deck: builds the template context from the validated scene and renders it.

Only numbers computed here and fixed identifiers in ``templates/liggghts/`` reach the deck; no string from
the scene does (LIGGGHTS has a ``shell`` command). A deck directory is self-contained:
``cd DIR && liggghts -in in.silo`` runs it and writes ``dumps/`` beside it. The engine-neutral numbers come
from :mod:`silowf.engines.silo_plan`, the dump columns from :mod:`silowf.engines.columns`, file names from
:mod:`silowf.rundir`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ...physics import rod_inertia
from ...resolved import ResolvedRecord
from ...rundir import COLUMNS_NAME, DECK_NAME, DUMP_DIR, DUMP_FILES, MESH_DIR, MESH_FILES, RESOLVED_NAME
from ...scene import Scene, resolve
from ..columns import BODY_PROPERTIES, CONTACT_COLUMNS, CONTACT_COLUMNS_MS, WALL_CONTACT_COLUMNS, columns_record
from ..deck_env import environment
from ..silo_plan import resolved_record, silo_context
from .geometry import write_silo_meshes


@dataclass(frozen=True)
class DeckPlan:
    """What a rendered deck contains, for the runner and the parser."""

    directory: Path
    deck: Path
    resolved: ResolvedRecord
    context: dict[str, Any]


def deck_context(scene: Scene, ranks: int = 1) -> dict[str, Any]:
    """Template context: the silo plan's numbers (SI) plus the LIGGGHTS syntax and flags derived from the scene."""
    res = resolve(scene)
    g, c = res.grains, res.contact
    d, L = g.diameter_m, g.length_m
    ctx = silo_context(scene, ranks)
    multisphere = ctx["multisphere"]
    superquadric = g.shape == "rod" and g.representation == "superquadric"
    if g.shape == "rod" and not (multisphere or superquadric):
        raise ValueError(f"grains.representation: LIGGGHTS decks support 'multisphere' and 'superquadric' rods "
                         f"(got {g['representation']!r})")
    friction_on = c.friction > 0 or c.wall_friction > 0
    tangential = "tangential history" if friction_on else "tangential no_history"
    ctx.update({
        "superquadric": superquadric,
        "friction_on": friction_on,
        "contact_model": f"model hooke/stiffness {tangential}" + (" surface superquadric" if superquadric else ""),
        "mesh": {k: f"{MESH_DIR}/{v}" for k, v in MESH_FILES.items()},
        "files": {k: f"{DUMP_DIR}/{v}" for k, v in DUMP_FILES.items()},
        "body_properties": list(BODY_PROPERTIES),
        "body_columns": " ".join(f"c_body_{p}" if len(cols) == 1 else
                                 " ".join(f"c_body_{p}[{k}]" for k in range(1, len(cols) + 1))
                                 for p, cols in BODY_PROPERTIES.items()),
        "contact_columns": " ".join(f"c_contacts[{k}]" for k in range(
            1, len(CONTACT_COLUMNS_MS if multisphere else CONTACT_COLUMNS) + 1)),
        "wall_contact_columns": " ".join(f"c_wall_contacts[{k}]"
                                         for k in range(1, len(WALL_CONTACT_COLUMNS) + 1)),
    })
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
    text = environment().get_template("liggghts/deck.in.j2").render(**ctx)
    directory.mkdir(parents=True, exist_ok=True)
    write_silo_meshes(directory / MESH_DIR, ctx["silo_radius"], ctx["orifice_radius"], ctx["counter_z"],
                      res.grains.diameter_m)
    (directory / DUMP_DIR).mkdir(exist_ok=True)
    (directory / DUMP_DIR / COLUMNS_NAME).write_text(json.dumps(columns_record(ctx["multisphere"]), indent=1) + "\n")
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
