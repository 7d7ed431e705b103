"""The LAMMPS engine's input: ``in.silo`` (LAMMPS commands in ``# @block`` sections, from
``templates/lammps/``), ``rod.mol`` for rods, ``lammps_plan.json`` (the numbers the child's phase loop needs),
``scene.resolved.json`` and ``dumps/columns.json``. Only numbers reach the input."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ...errors import InputError
from ...resolved import ResolvedRecord, ResolvedScene
from ...rundir import (COLUMNS_NAME, DECK_NAME, DUMP_DIR, DUMP_FILES, LAMMPS_MOLECULE, LAMMPS_PLAN,
                       LAMMPS_RAW_DIR, LAMMPS_RAW_FILES, LAMMPS_RIGID_FILE, RESOLVED_NAME)
from ..columns import columns_record
from ..deck_env import environment
from ..silo_plan import silo_context

#: Thickness of the region disk that carries the base plate's face, in grain diameters: negligible, so
#: that the orifice cylinder's side (kept only within the disk) never acts on a grain.
PLATE_THICKNESS_D = 1e-12


def input_context(scene, ranks: int = 1) -> dict[str, Any]:
    """Template context for ``templates/lammps/``: the silo plan's numbers (:mod:`silowf.engines.silo_plan`)
    plus LAMMPS-specific ones."""
    from ...physics import rod_inertia
    from ...scene import resolve

    ctx = silo_context(scene, ranks=ranks)
    res = resolve(scene)
    g, c = res.grains, res.contact
    d, L, m = g.diameter_m, g.length_m, g.mass_kg
    multisphere = ctx["multisphere"]
    n_sph = g.spheres_per_rod if multisphere else 1
    kn, kt, e = c.kn_N_per_m, c.kt_N_per_m, c.restitution

    def model(mu: float) -> str:
        tang = f"tangential linear_history {kt!r} 1.0 {mu!r}" if mu > 0 else "tangential linear_nohistory 1.0 0.0"
        return f"hooke {kn!r} {e!r} damping coeff_restitution {tang}"

    half = max(L / 2.0, d / 2.0)
    ins = ctx["insert"]
    # LIGGGHTS inserts whole grains inside the region (all_in yes); LAMMPS places centres (of mass), so
    # the centres' region is the LIGGGHTS region shrunk by the grain's half extent.
    insert = {"radius": ins["radius"] - (half - 0.5 * d), "zlo": max(ins["zlo"], half + 0.05 * d),
              "zhi": ins["zhi"] - half}
    insert["zhi"] = max(insert["zhi"], insert["zlo"] + d)
    if insert["radius"] <= 0:
        raise InputError("silo.diameter: no room to insert the grains; make the silo wider")
    counter_z = ctx["counter_z"]
    run_dir_files = {
        "timeseries": f"{DUMP_DIR}/{DUMP_FILES['timeseries']}", "grains": f"{DUMP_DIR}/{DUMP_FILES['grains']}",
        "molecule": LAMMPS_MOLECULE, "rigid_infile": LAMMPS_RIGID_FILE,
        **{f"raw_{role}": f"{LAMMPS_RAW_DIR}/{name}" for role, name in LAMMPS_RAW_FILES.items()}}
    ctx.update(
        pair_model=model(c.friction),
        wall_model=model(c.wall_friction),
        diameter=d,
        plate_radius=ctx["silo_radius"] + 2.0 * d,
        plate_thickness=PLATE_THICKNESS_D * d,
        hole_zlo=ctx["box"]["zlo"] - 10.0 * L, hole_zhi=ctx["box"]["zhi"] + 10.0 * L,
        insert=insert,
        overlap=d * 1.0001,
        maxtry=10000,
        n_spheres=n_sph,
        n_atoms_total=g.count * n_sph,
        delete_z=counter_z - 0.5 * L - 0.5 * d,
        comm_cutoff=L + 2.0 * ctx["neighbor_skin"] + d,
        files=run_dir_files,
    )
    if multisphere:
        half_axis = (L - d) / 2.0
        ctx["sphere_x"] = [(-half_axis + 2.0 * half_axis * k / (n_sph - 1)) for k in range(n_sph)]
        ctx["sphere_mass"] = m / n_sph
        i_ax, i_perp = rod_inertia(d, L, g.density_kg_m3)
        ctx["inertia_axial"], ctx["inertia_perp"] = i_ax, i_perp
    return ctx


def child_plan(ctx: dict[str, Any], res: ResolvedScene) -> dict[str, Any]:
    """Numbers the child's phase loop needs (no strings from the scene)."""
    c = res.contact
    g = res.grains
    plan = {
        "multisphere": ctx["multisphere"],
        "n_grains": g.count, "n_spheres": ctx["n_spheres"],
        "chunk_steps": ctx["chunk_steps"], "settle_chunks": ctx["settle_chunks"],
        "settle_ke_total": ctx["settle_ke_total"],
        "open_steps": ctx["open_steps_down"] + ctx["open_steps_side"],
        "discharge_chunks": ctx["discharge_chunks"], "clog_chunks": ctx["clog_chunks"],
        "dt": ctx["dt"],
        "rim": {"radius": ctx["orifice_radius"], "grain_radius": g.diameter_m / 2.0,
                "kn": c.kn_N_per_m, "kt": c.kt_N_per_m if c.wall_friction > 0 else 0.0,
                "eta_n": g.mass_kg * c.gamman_grain_wall_per_s,
                "eta_t": g.mass_kg * c.gamman_grain_wall_per_s if c.wall_friction > 0 else 0.0,
                "mu": c.wall_friction, "dt": ctx["dt"]},
        "rigid": None,
        "measure": list(ctx["measure"]),
        "files": ctx["files"],
    }
    if ctx["multisphere"]:
        plan["rigid"] = {"mass": g.mass_kg, "inertia_axial": ctx["inertia_axial"],
                         "inertia_perp": ctx["inertia_perp"], "n_spheres": ctx["n_spheres"]}
    return plan


def render_input(scene, directory: str | Path, ranks: int = 1) -> ResolvedRecord:
    """Write the LAMMPS input and its companions into ``directory``; return the resolved record written."""
    from ...scene import canonical_scene, resolve

    directory = Path(directory)
    ctx = input_context(scene, ranks=ranks)
    res = resolve(scene)
    env = environment()
    text = env.get_template("lammps/silo.in.j2").render(**ctx)
    directory.mkdir(parents=True, exist_ok=True)
    (directory / DUMP_DIR).mkdir(exist_ok=True)
    (directory / LAMMPS_RAW_DIR).mkdir(exist_ok=True)
    if ctx["multisphere"]:
        (directory / ctx["files"]["molecule"]).write_text(env.get_template("lammps/rod.mol.j2").render(**ctx))
    (directory / DUMP_DIR / COLUMNS_NAME).write_text(json.dumps(columns_record(ctx["multisphere"]), indent=1) + "\n")
    # atoms per grain: the spheres of a multisphere rod, 1 for a sphere (LAMMPS runs no other grains: check())
    resolved = ResolvedRecord.of(
        res, scene=canonical_scene(scene), scene_hash=ctx["scene_hash"], atoms_per_grain=res.grains.spheres_per_rod,
        deck={"dt_s": ctx["dt"], "chunk_steps": ctx["chunk_steps"], "ts_every": ctx["ts_every"],
              "dump_every": ctx["dump_every"], "counter_z_m": ctx["counter_z"],
              "engine_seeds": ctx["seeds"], "ranks": ranks, "engine": "lammps"})
    (directory / RESOLVED_NAME).write_text(json.dumps(resolved.to_json_dict(), indent=1) + "\n")
    (directory / LAMMPS_PLAN).write_text(json.dumps(child_plan(ctx, res), indent=1) + "\n")
    (directory / DECK_NAME).write_text(text)
    return resolved
