"""``silowf validate``: how far is a LIGGGHTS multisphere rod from the exact spherocylinder?

Two measurements (method and measured numbers: ``docs/validation.md``):

1. **Same configuration** (:func:`compare_configuration`, :func:`same_configuration`): the settled
   LIGGGHTS packing (first trajectory frame: grain centres and axes at the opening) is handed to the
   reference spherocylinder engine (``silowf.reference.evaluate_forces``, velocities zero by default),
   and the per-grain net contact force and torque (about the grain centre) are compared with the
   LIGGGHTS contact dump summed per grain, normalised by m_p g (torques by m_p g L). The cylinder is a
   primitive wall in LIGGGHTS and not dumped, so cylinder contacts are excluded on the reference side
   too (their size is reported in a separate column). Repeated for n spheres per rod (one settle each).
2. **Same scene** (:func:`validate`, via :func:`run_metrics` and :func:`compare_runs`): the scene run with LIGGGHTS (multisphere) and with the
   reference engine, ``seeds`` seeds each; flow rate, settled packing fraction, basal force and the
   coarse-grained orifice-region fields, with relative differences against the seed-to-seed spread.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from .errors import InputError
from .resolved import ResolvedRecord, load_resolved
from .rundir import (DISCHARGE_CSV, DUMP_DIR, DUMP_FILES, FIELDS_AVG_H5, ORIFICE_CSV, RESOLVED_NAME, TRAJECTORY,
                     load_summary)

# wall kinds as in silowf.reference: 0 grain, 1 cylinder, 2 plate (incl. rim), 3 plug
GRAIN, CYLINDER, PLATE, PLUG = 0, 1, 2, 3
#: ``wall_mesh`` index → wall kind in a LIGGGHTS run (``fix wall_base … meshes plate plug``)
LIGGGHTS_MESH_KIND = {0: PLATE, 1: PLUG}
#: in a reference-engine run the wall "mesh" column is the wall kind itself
REFERENCE_MESH_KIND = {1: CYLINDER, 2: PLATE, 3: PLUG}


# ====================================================================== contact tables
@dataclass
class ContactTable:
    """Contacts of one configuration: ``i``, ``j`` (grain rows, -1 wall), ``kind`` (0 grain, 1 cylinder,
    2 plate, 3 plug), ``force`` (on i from j, N), ``contact_point`` (m), optional ``normal`` (unit, from
    j/wall towards i) and ``overlap`` (m)."""

    i: np.ndarray
    j: np.ndarray
    kind: np.ndarray
    force: np.ndarray
    contact_point: np.ndarray
    normal: np.ndarray | None = None
    overlap: np.ndarray | None = None

    def select(self, mask: np.ndarray) -> "ContactTable":
        return ContactTable(self.i[mask], self.j[mask], self.kind[mask], self.force[mask],
                            self.contact_point[mask],
                            None if self.normal is None else self.normal[mask],
                            None if self.overlap is None else self.overlap[mask])

    def normal_part(self) -> "ContactTable":
        """The same contacts with only the normal component of each force (needs ``normal``)."""
        if self.normal is None:
            raise ValueError("contact table has no normals")
        fn = np.einsum("ij,ij->i", self.force, self.normal)[:, None] * self.normal
        return ContactTable(self.i, self.j, self.kind, fn, self.contact_point, self.normal, self.overlap)


def table_from_trajectory(c: dict, mesh_kind: dict[int, int], atom_positions: dict[int, np.ndarray] | None = None
                          ) -> ContactTable:
    """A :class:`ContactTable` from ``Trajectory.frame_contacts(f)``.

    ``mesh_kind`` maps ``wall_mesh`` to wall kinds (:data:`LIGGGHTS_MESH_KIND`,
    :data:`REFERENCE_MESH_KIND`). With ``atom_positions`` (atom id → sphere centre) the normals of a
    sphere contact are ``(x_sphere_i − contact point)/|…|`` (LIGGGHTS puts the contact point on the line
    of centres, for walls too)."""
    i = np.asarray(c["i"], np.int64)
    j = np.asarray(c["j"], np.int64)
    wall = np.asarray(c["wall"], bool)
    mesh = np.asarray(c.get("wall_mesh", np.full(len(i), -1)), np.int64)
    kind = np.zeros(len(i), np.int64)
    for m, k in mesh_kind.items():
        kind[wall & (mesh == m)] = k
    unknown = wall & ~np.isin(mesh, list(mesh_kind))
    if np.any(unknown):
        raise ValueError(f"wall contacts on unknown meshes {sorted(set(mesh[unknown].tolist()))}")
    F = np.asarray(c["force"], float).reshape(-1, 3)
    C = np.asarray(c["contact_point"], float).reshape(-1, 3)
    normal = None
    if atom_positions is not None:
        xa = np.array([atom_positions[int(a)] for a in np.asarray(c["atom_i"], np.int64)]).reshape(-1, 3)
        v = xa - C
        normal = v / np.linalg.norm(v, axis=1, keepdims=True)
    return ContactTable(i, np.where(wall, -1, j), kind, F, C, normal)


def table_from_reference(c: dict) -> ContactTable:
    """A :class:`ContactTable` from the contacts dict of ``evaluate_forces`` / ``ReferenceEngine.contacts``."""
    i = np.asarray(c["i"], np.int64)
    return ContactTable(i, np.asarray(c["j"], np.int64), np.asarray(c["wall"], np.int64),
                        np.asarray(c["force"], float).reshape(-1, 3),
                        np.asarray(c["contact_point"], float).reshape(-1, 3),
                        np.asarray(c["normal"], float).reshape(-1, 3) if "normal" in c else None,
                        np.asarray(c["overlap"], float) if "overlap" in c else None)


def per_grain(table: ContactTable, positions: np.ndarray, kinds: Iterable[int] = (GRAIN, PLATE, PLUG)
              ) -> tuple[np.ndarray, np.ndarray]:
    """Net contact force and torque about the grain centre, (n,3) each, from the contacts of ``kinds``.

    A pair row (force on i from j) adds F to i and −F to j at the same contact point; a wall row adds F
    to i. Torque: Σ (c − x_grain) × F."""
    x = np.asarray(positions, float)
    n = len(x)
    F, T = np.zeros((n, 3)), np.zeros((n, 3))
    t = table.select(np.isin(table.kind, list(kinds)))
    np.add.at(F, t.i, t.force)
    np.add.at(T, t.i, np.cross(t.contact_point - x[t.i], t.force))
    pair = t.j >= 0
    jj = t.j[pair]
    np.add.at(F, jj, -t.force[pair])
    np.add.at(T, jj, np.cross(t.contact_point[pair] - x[jj], -t.force[pair]))
    return F, T


def error_stats(a: np.ndarray, b: np.ndarray, scale: float) -> dict[str, float]:
    """Statistics of |a − b|/scale per grain (rows): median, mean, rms, p95, max."""
    e = np.linalg.norm(np.asarray(a) - np.asarray(b), axis=1) / scale
    if e.size == 0:
        return {k: math.nan for k in ("median", "mean", "rms", "p95", "max")}
    return {"median": float(np.median(e)), "mean": float(e.mean()), "rms": float(np.sqrt(np.mean(e ** 2))),
            "p95": float(np.percentile(e, 95)), "max": float(e.max())}


def valley_depth(d: float, L: float, n: int) -> float:
    """Depth of the dip between neighbouring spheres of an n-sphere rod below the spherocylinder
    surface: r (1 − sqrt(1 − (s/2r)²)), s = (L − d)/(n − 1)."""
    if n < 2 or L <= d:
        return 0.0
    r, s = d / 2.0, (L - d) / (n - 1)
    return r * (1.0 - math.sqrt(max(0.0, 1.0 - (s / (2 * r)) ** 2)))


# ====================================================================== same configuration
def compare_configuration(resolved: ResolvedRecord, positions, axes, engine: ContactTable, *, velocities=None,
                          angular_velocities=None, engine_basal_plate_N: float | None = None
                          ) -> dict[str, Any]:
    """Reference spherocylinder forces on a configuration vs an engine's contact table.

    ``positions``/``axes`` (n,3): grain centres and unit axes; ``engine``: the engine's contacts (grain
    rows index ``positions``; no cylinder contacts are used from it). ``velocities``/
    ``angular_velocities`` None = zero (then the reference tangential forces are zero, and its normal
    forces are kn δ). Returns per-grain error statistics (force / m_p g, torque / m_p g L; all contacts
    but the cylinder; and normal parts only when the engine table has normals), the cylinder force the
    reference adds (not compared), basal forces and overlap statistics.
    """
    from .reference import evaluate_forces
    from .engines.reference.child import params_from_resolved

    p, geo = params_from_resolved(resolved)
    x = np.ascontiguousarray(positions, float)
    a = np.ascontiguousarray(axes, float)
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    _, _, rc = evaluate_forces(p, x, a, velocities, angular_velocities, geometry=geo)
    ref = table_from_reference(rc)
    g = resolved.grains
    m, grav = g.mass_kg, resolved.gravity_m_per_s2
    mg, L = m * grav, g.length_m
    n = len(x)
    no_cyl = (GRAIN, PLATE, PLUG)
    Fr, Tr = per_grain(ref, x, no_cyl)
    Fe, Te = per_grain(engine, x, no_cyl)
    Fcyl, _ = per_grain(ref, x, (CYLINDER,))
    out: dict[str, Any] = {
        "n_grains": n,
        "force": error_stats(Fe, Fr, mg),
        "torque": error_stats(Te, Tr, mg * L),
        "engine_force_mean_over_mg": float(np.mean(np.linalg.norm(Fe, axis=1)) / mg),
        "reference_force_mean_over_mg": float(np.mean(np.linalg.norm(Fr, axis=1)) / mg),
        "reference_cylinder_force_mean_over_mg": float(np.mean(np.linalg.norm(Fcyl, axis=1)) / mg),
        "engine_contacts_per_grain": float(2 * np.sum(engine.kind == GRAIN) + np.sum(engine.kind >= PLATE)) / n,
        "reference_contacts_per_grain": float(2 * np.sum(ref.kind == GRAIN) + np.sum(ref.kind >= PLATE)) / n,
    }
    if engine.normal is not None:
        Fen, Ten = per_grain(engine.normal_part(), x, no_cyl)
        out["force_normal"] = error_stats(Fen, Fr, mg)
        out["torque_normal"] = error_stats(Ten, Tr, mg * L)
        # engine overlaps from the normal force (kn δ, damping neglected: the packing is settled)
        fn = np.einsum("ij,ij->i", engine.force, engine.normal)
        eng_ov = fn[engine.kind == GRAIN] / resolved.contact.kn_N_per_m
        out["engine_pair_overlap_median_over_d"] = float(np.median(eng_ov)) / g.diameter_m if eng_ov.size else math.nan
    if ref.overlap is not None:
        ov = ref.overlap[ref.kind == GRAIN]
        out["reference_pair_overlap_median_over_d"] = float(np.median(ov)) / g.diameter_m if ov.size else math.nan
        out["reference_pair_overlap_p95_over_d"] = float(np.percentile(ov, 95)) / g.diameter_m if ov.size else math.nan
    W = n * mg
    ref_plate = float(ref.force[ref.kind == PLATE, 2].sum())
    ref_plug = float(ref.force[ref.kind == PLUG, 2].sum())
    eng_plate = float(engine.force[engine.kind == PLATE, 2].sum())
    eng_plug = float(engine.force[engine.kind == PLUG, 2].sum())
    out["basal"] = {"W_N": W, "reference_plate_N": ref_plate, "reference_plug_N": ref_plug,
                    "engine_plate_N": eng_plate, "engine_plug_N": eng_plug,
                    "engine_timeseries_plate_N": engine_basal_plate_N,
                    "rel_error_total": (ref_plate + ref_plug - eng_plate - eng_plug) / (eng_plate + eng_plug)
                    if eng_plate + eng_plug else math.nan}
    if engine_basal_plate_N:
        out["basal"]["rel_error_plate_vs_timeseries"] = (ref_plate - engine_basal_plate_N) / engine_basal_plate_N
    return out


def _first_atom_positions(run_dir: Path) -> dict[int, np.ndarray] | None:
    from .io import iter_dump_frames

    path = run_dir / DUMP_DIR / DUMP_FILES["grains"]
    if not path.is_file():
        return None
    for fr in iter_dump_frames(path):
        xs = [k for k in ("x", "xu") if k in fr.data][0]
        pos = np.column_stack([fr[xs], fr[xs.replace("x", "y")], fr[xs.replace("x", "z")]])
        return dict(zip(np.asarray(fr["id"], np.int64).tolist(), pos))
    return None


def same_configuration(run_dir: str | Path, velocities: str = "zero", frame: int = 0) -> dict[str, Any]:
    """:func:`compare_configuration` on frame ``frame`` (default the settled packing at the opening) of a
    finished LIGGGHTS multisphere run. ``velocities``: "zero" or "dumped" (the frame's v and ω)."""
    from .io import read_trajectory

    run_dir = Path(run_dir)
    resolved = load_resolved(run_dir / RESOLVED_NAME)
    tr = read_trajectory(run_dir / TRAJECTORY)
    if tr.contacts is None:
        raise InputError(f"{run_dir}: trajectory has no contacts (measure 'contacts' and 'wall_contacts')")
    pres = tr["present"][frame]
    if not np.all(pres):
        raise InputError(f"{run_dir}: frame {frame} does not hold every grain")
    x, a = tr["position"][frame], tr["axis"][frame]
    engine_name = tr.attrs.get("engine", resolved.scene["engine"])
    mesh_kind = REFERENCE_MESH_KIND if engine_name == "reference" else LIGGGHTS_MESH_KIND
    atoms = _first_atom_positions(run_dir) if frame == 0 and engine_name != "reference" else None
    table = table_from_trajectory(tr.frame_contacts(frame), mesh_kind, atoms)
    table = table.select(table.kind != CYLINDER)
    v = w = None
    if velocities == "dumped":
        v, w = np.nan_to_num(tr["velocity"][frame]), np.nan_to_num(tr["angular_velocity"][frame])
    elif velocities != "zero":
        raise ValueError("velocities must be 'zero' or 'dumped'")
    fb = None
    if tr.timeseries is not None and len(tr.timeseries["time_s"]):
        ts = tr.timeseries
        k = int(np.argmin(np.abs(ts["time_s"] - tr["time"][frame])))
        fb = float(ts["basal_force_N"][k])
    out = compare_configuration(resolved, x, a, table, velocities=v, angular_velocities=w,
                                engine_basal_plate_N=fb)
    g, n = resolved.grains, resolved.atoms_per_grain  # the spheres of the rods the engine ran (1: exact)
    out.update(spheres_per_rod=n, run_dir=str(run_dir), velocities=velocities,
               valley_depth_over_d=valley_depth(g.diameter_m, g.length_m, n) / g.diameter_m)
    return out


FORCE_COLUMNS = ["spheres_per_rod", "n_grains", "valley_depth_over_d", "force_median", "force_p95",
                 "force_normal_median", "force_normal_p95", "torque_median", "torque_p95",
                 "torque_normal_median", "engine_force_mean", "reference_force_mean",
                 "reference_cylinder_force_mean", "engine_contacts_per_grain", "reference_contacts_per_grain",
                 "reference_pair_overlap_median_over_d", "engine_pair_overlap_median_over_d",
                 "basal_W_N", "basal_engine_timeseries_N", "basal_engine_dump_N", "basal_reference_N",
                 "basal_rel_error"]


def force_row(r: dict) -> dict[str, Any]:
    b = r["basal"]
    fn = r.get("force_normal", {})
    return {"spheres_per_rod": r["spheres_per_rod"], "n_grains": r["n_grains"],
            "valley_depth_over_d": r["valley_depth_over_d"],
            "force_median": r["force"]["median"], "force_p95": r["force"]["p95"],
            "force_normal_median": fn.get("median", math.nan), "force_normal_p95": fn.get("p95", math.nan),
            "torque_median": r["torque"]["median"], "torque_p95": r["torque"]["p95"],
            "torque_normal_median": r.get("torque_normal", {}).get("median", math.nan),
            "engine_force_mean": r["engine_force_mean_over_mg"],
            "reference_force_mean": r["reference_force_mean_over_mg"],
            "reference_cylinder_force_mean": r["reference_cylinder_force_mean_over_mg"],
            "engine_contacts_per_grain": r["engine_contacts_per_grain"],
            "reference_contacts_per_grain": r["reference_contacts_per_grain"],
            "reference_pair_overlap_median_over_d": r.get("reference_pair_overlap_median_over_d", math.nan),
            "engine_pair_overlap_median_over_d": r.get("engine_pair_overlap_median_over_d", math.nan),
            "basal_W_N": b["W_N"], "basal_engine_timeseries_N": b["engine_timeseries_plate_N"],
            "basal_engine_dump_N": b["engine_plate_N"] + b["engine_plug_N"],
            "basal_reference_N": b["reference_plate_N"] + b["reference_plug_N"],
            "basal_rel_error": b["rel_error_total"]}


# ====================================================================== same scene
SCENE_METRICS = ["packing_fraction_settled", "mean_flow_rate_grains_per_s", "initial_flow_rate_grains_per_s",
                 "mean_Fb_over_W", "orifice_phi", "orifice_vz_m_per_s", "orifice_Ozz"]


def run_metrics(run_dir: str | Path, fields: bool = True) -> dict[str, Any]:
    """Scalars of one finished run for the same-scene table (computes the CG fields if needed):
    settled packing fraction, mean flow rate (grains/s) and F_b/(N m_p g) over the steady interval,
    the initial flow rate, and ⟨φ⟩, ⟨v_z⟩, ⟨O_zz⟩ of the orifice region averaged over the frames in the
    steady interval."""
    import pandas as pd

    run_dir = Path(run_dir)
    s = load_summary(run_dir)
    res = load_resolved(run_dir / RESOLVED_NAME)
    dc = pd.read_csv(run_dir / DISCHARGE_CSV)
    t = dc["time_s"].to_numpy()
    t0, t1 = s.steady_window(s.open_time_s or float(t[0]), float(t[-1]))
    sel = (dc["time_s"] >= t0) & (dc["time_s"] <= t1)
    if not sel.any():
        sel = dc["time_s"] >= dc["time_s"].iloc[0]
    if s.n_grains_inserted is None:
        raise InputError(f"{s.path}: field 'n_grains_inserted' is missing (not a finished run)")
    W = s.n_grains_inserted * res.grains.mass_kg * res.gravity_m_per_s2
    out = {"packing_fraction_settled": s.packing_fraction_settled,
           "mean_flow_rate_grains_per_s": float(dc.loc[sel, "flow_rate_grains_per_s"].mean()),
           "initial_flow_rate_grains_per_s": s.initial_flow_rate_grains_per_s,
           "mean_Fb_over_W": float(dc.loc[sel, "basal_force_N"].mean()) / W,
           "steady_window_s": [t0, t1]}
    if fields:
        csvp = run_dir / ORIFICE_CSV
        if not csvp.is_file() or not (run_dir / FIELDS_AVG_H5).is_file():
            from cg.run_fields import compute_run_fields
            compute_run_fields(run_dir, out=run_dir / FIELDS_AVG_H5, times=[(t0, t1)], plot=False)
        orr = pd.read_csv(csvp)
        osel = (orr["time_s"] >= t0) & (orr["time_s"] <= t1)
        if not osel.any():
            osel = orr["time_s"] > orr["time_s"].iloc[0]
        out.update(orifice_phi=float(orr.loc[osel, "phi"].mean()),
                   orifice_vz_m_per_s=float(orr.loc[osel, "vz_m_per_s"].mean()),
                   orifice_Ozz=float(orr.loc[osel, "Ozz"].mean()))
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in out.items()}


def compare_runs(runs_a: Sequence[dict], runs_b: Sequence[dict], metrics: Sequence[str] = SCENE_METRICS
                 ) -> list[dict[str, Any]]:
    """Rows (one per metric): mean and spread (max − min over seeds) of engine a and b, the relative
    difference (b − a)/|a|, the relative spread (larger of the two spreads / |a|) and whether the
    difference is resolved (|difference| > spread; None with one seed per engine)."""
    rows = []
    for k in metrics:
        va = np.array([r[k] for r in runs_a if r.get(k) is not None], float)
        vb = np.array([r[k] for r in runs_b if r.get(k) is not None], float)
        ma = float(va.mean()) if va.size else math.nan
        mb = float(vb.mean()) if vb.size else math.nan
        sa = float(np.ptp(va)) if va.size > 1 else math.nan
        sb = float(np.ptp(vb)) if vb.size > 1 else math.nan
        rel = (mb - ma) / abs(ma) if ma not in (0.0,) and math.isfinite(ma) else math.nan
        spread = np.nanmax([sa, sb]) if (math.isfinite(sa) or math.isfinite(sb)) else math.nan
        rspread = spread / abs(ma) if math.isfinite(spread) and ma else math.nan
        resolved = None if not math.isfinite(rspread) else bool(abs(rel) > rspread)
        rows.append({"quantity": k, "a_mean": ma, "a_spread": sa, "b_mean": mb, "b_spread": sb,
                     "rel_diff": rel, "rel_spread": rspread, "resolved": resolved,
                     "n_a": int(va.size), "n_b": int(vb.size)})
    return rows


# ====================================================================== output
def _fmt(v: Any) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no (within spread)"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, float):
        return "–" if not math.isfinite(v) else f"{v:.4g}"
    return str(v)


def write_table(rows: list[dict], columns: Sequence[str], csv_path: Path, md_path: Path | None = None) -> str:
    """Write rows as CSV (and Markdown); returns the Markdown text."""
    with open(csv_path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(columns), extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in columns})
    md = "| " + " | ".join(columns) + " |\n|" + "---|" * len(columns) + "\n"
    md += "".join("| " + " | ".join(_fmt(r.get(k)) for k in columns) + " |\n" for r in rows)
    if md_path is not None:
        md_path.write_text(md)
    return md


def _plot_forces(rows: list[dict], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = [r["spheres_per_rod"] for r in rows]
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.6))
    for key, lab in (("force_median", "|ΔF| median"), ("force_p95", "|ΔF| p95"),
                     ("force_normal_median", "|ΔF_n| median"), ("torque_median", "|ΔT|/L median")):
        ax[0].loglog(n, [r[key] for r in rows], "o-", label=lab)
    ax[0].set_xlabel("spheres per rod n")
    ax[0].set_ylabel("per-grain error / m_p g")
    ax[0].legend(fontsize=7)
    ax[1].semilogx(n, [r["basal_rel_error"] for r in rows], "o-")
    ax[1].axhline(0, color="k", lw=0.5)
    ax[1].set_xlabel("spheres per rod n")
    ax[1].set_ylabel("basal force: (ref − LIGGGHTS)/LIGGGHTS")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_scene(runs: dict[str, list[Path]], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    from cg import Fields

    fig = plt.figure(figsize=(12, 7))
    ax1 = fig.add_subplot(2, 3, 1)
    ax2 = fig.add_subplot(2, 3, 2)
    ax3 = fig.add_subplot(2, 3, 3)
    colors = {"liggghts": "C0", "reference": "C3"}
    for eng, dirs in runs.items():
        for k, d in enumerate(dirs):
            dc = pd.read_csv(d / DISCHARGE_CSV)
            lab = f"{eng} seed {k + 1}"
            ls = "-" if k == 0 else "--"
            ax1.plot(dc["t_since_open_s"] if "t_since_open_s" in dc else dc["time_s"], dc["flow_rate_grains_per_s"],
                     ls, color=colors.get(eng), label=lab)
            ax2.plot(dc["m_over_mDsilo"], dc["Fb_over_WDsilo"], ls, color=colors.get(eng), label=lab)
            if (d / ORIFICE_CSV).is_file():
                orr = pd.read_csv(d / ORIFICE_CSV)
                ax3.plot(orr["time_s"] - orr["time_s"].iloc[0], orr["phi"], ls, color=colors.get(eng), label=lab)
    ax1.set_xlabel("t − t_open (s)"), ax1.set_ylabel("flow rate (grains/s)"), ax1.legend(fontsize=7)
    ax2.set_xlabel("m/m_Dsilo"), ax2.set_ylabel("F_b/W_Dsilo")
    ax3.set_xlabel("t − t_open (s)"), ax3.set_ylabel("orifice ⟨φ⟩")
    # (r, z) maps of the time-averaged packing fraction and v_z, first seed of each engine
    col = 0
    for eng, dirs in runs.items():
        fp = dirs[0] / FIELDS_AVG_H5
        if not fp.is_file():
            continue
        import h5py
        with h5py.File(fp, "r") as h5:
            fl = Fields.from_hdf5(h5["snapshots/avg_00"])
        gr = fl.grid
        ext = [0, gr.r_max * 1e3, gr.z_lower * 1e3, gr.z_upper * 1e3]
        for row, (name, data, cmap) in enumerate((("φ", fl.packing_fraction, "viridis"),
                                                  ("v_z (m/s)", fl.velocity[..., 2], "coolwarm"))):
            ax = fig.add_subplot(2, 6, 7 + 2 * col + row)
            im = ax.imshow(np.asarray(data).T, origin="lower", extent=ext, aspect="auto", cmap=cmap)
            ax.set_title(f"{eng}: ⟨{name}⟩", fontsize=8)
            ax.set_xlabel("r (mm)", fontsize=7)
            fig.colorbar(im, ax=ax)
        col += 1
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# ====================================================================== orchestration
def parse_spheres(text: str) -> list[int]:
    try:
        ns = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise InputError(f"--spheres: a comma-separated list of integers (got {text!r})") from None
    if not ns or any(not 2 <= n <= 64 for n in ns):
        raise InputError(f"--spheres: each must be within 2–64 (got {text!r})")
    return sorted(set(ns))


def _variant(scene, **changes):
    """A copy of ``scene`` with dotted-key changes, validated (raises InputError)."""
    from .campaign.keys import set_path
    from .scene import canonical_scene, scene_from_dict

    data = canonical_scene(scene)
    for key, val in changes.items():
        set_path(data, tuple(key.split(".")), val)
    return scene_from_dict(data, source="validate")


QUICK_GRAINS = 120


def validate(scene_path: str | Path, out_dir: str | Path, spheres: Sequence[int] | None = None, seeds: int = 2,
             quick: bool = False, overwrite: bool = False, show_progress: bool = False,
             log=print) -> dict[str, Any]:
    """Run both measurements for ``scene_path`` into ``out_dir``; returns the results (also written as
    ``forces.csv/.md``, ``scene_compare.csv/.md``, ``forces.png``, ``scene_compare.png``, ``validation.json``)."""
    from .rundir import is_finished, read_summary
    from .runner import run_scene
    from .scene import load_scene, scene_hash

    scene = load_scene(scene_path)
    if scene.grains.shape != "rod":
        raise InputError("validate: grains.shape must be 'rod' (the comparison is multisphere vs spherocylinder)")
    if not 1 <= seeds <= 8:
        raise InputError(f"--seeds: must be within 1–8 (got {seeds})")
    if spheres is None:
        spheres = [2, 3] if quick else [2, 3, 5, 9]
    if quick:
        seeds = 1
        scene = _variant(scene, **{"grains.count": min(scene.grains.count or 10 ** 9, QUICK_GRAINS),
                                   "grains.fill_height": None,
                                   "time.max_settle_time": min(scene.time.max_settle_time, 0.8),
                                   "time.max_discharge_time": min(scene.time.max_discharge_time, 1.0),
                                   "time.dump_interval": min(scene.time.dump_interval, 0.01)})
    base = _variant(scene, **{"engine": "liggghts", "grains.representation": "multisphere"})
    measure = list(dict.fromkeys(list(base.measure) + ["discharge", "basal_force", "grains", "contacts",
                                                       "wall_contacts"]))
    base = _variant(base, measure=measure)  # validated: its derived scene is made
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"-o {out}: exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    runs = out / "runs"

    def run(sc, d: Path, engine: str) -> Path:
        s = read_summary(d)
        if not overwrite and is_finished(d) and s and s.get("scene_hash") == scene_hash(sc):
            log(f"  reusing {d}")
            return d
        log(f"  running {engine}: {d}")
        run_scene(sc, d, engine=engine, overwrite=True, show_progress=show_progress)
        return d

    # ---- 1. same configuration, n spheres per rod
    log("same-configuration forces (LIGGGHTS settle, reference forces on the packing):")
    force_results = []
    for n in spheres:
        sc = _variant(base, **{"grains.spheres_per_rod": n, "time.max_discharge_time": 0.001,
                               "time.dump_interval": 1.0})
        d = run(sc, runs / f"forces-n{n}", "liggghts")
        force_results.append(same_configuration(d))
    frows = [force_row(r) for r in force_results]
    md_f = write_table(frows, FORCE_COLUMNS, out / "forces.csv", out / "forces.md")
    _plot_forces(frows, out / "forces.png")

    # ---- 2. same scene, both engines, seeds
    log("same-scene runs (LIGGGHTS multisphere vs reference spherocylinder):")
    dirs: dict[str, list[Path]] = {"liggghts": [], "reference": []}
    metrics: dict[str, list[dict]] = {"liggghts": [], "reference": []}
    # no contact dumps here: the orifice-region fields need positions, velocities and axes only
    scene_measure = [m for m in base.measure if m not in ("contacts", "wall_contacts")]
    for k in range(seeds):
        seed = int(base.seed) + k
        for eng in ("liggghts", "reference"):
            sc = _variant(base, seed=seed, engine=eng, measure=scene_measure,
                          **({"grains.representation": "exact"} if eng == "reference" else {}))
            d = run(sc, runs / f"scene-{eng}-seed{seed}", eng)
            dirs[eng].append(d)
            metrics[eng].append(run_metrics(d))
    srows = compare_runs(metrics["liggghts"], metrics["reference"])
    cols = ["quantity", "a_mean", "a_spread", "b_mean", "b_spread", "rel_diff", "rel_spread", "resolved"]
    md_s = write_table(srows, cols, out / "scene_compare.csv", out / "scene_compare.md")
    md_s = md_s.replace("a_mean", "LIGGGHTS").replace("a_spread", "LIGGGHTS spread").replace(
        "b_mean", "reference").replace("b_spread", "reference spread")
    (out / "scene_compare.md").write_text(md_s)
    _plot_scene(dirs, out / "scene_compare.png")
    result = {"scene": str(scene_path), "quick": quick, "spheres": list(spheres), "seeds": seeds,
              "forces": force_results, "scene_runs": {e: [str(d) for d in v] for e, v in dirs.items()},
              "scene_metrics": metrics, "scene_compare": srows}
    from .rundir import json_safe
    (out / "validation.json").write_text(json.dumps(json_safe(result), indent=1) + "\n")
    log("\nsame configuration (per-grain |ΔF|/m_p g, |ΔT|/m_p g L; basal (ref − LIGGGHTS)/LIGGGHTS):")
    log(md_f)
    log(f"same scene (LIGGGHTS n = {base.grains.spheres_per_rod} vs reference, {seeds} seed(s) each):")
    log(md_s)
    return result


def _cmd_validate(a: argparse.Namespace) -> int:
    validate(a.scene, a.output, spheres=None if a.spheres is None else parse_spheres(a.spheres), seeds=a.seeds, quick=a.quick,
             overwrite=a.overwrite, show_progress=not a.quiet)
    print(f"wrote {a.output}")
    return 0


def register(subparsers) -> None:
    """Add ``silowf validate`` to the CLI's subparsers."""
    v = subparsers.add_parser("validate", help="LIGGGHTS multisphere vs the reference spherocylinder engine")
    v.add_argument("scene")
    v.add_argument("-o", "--output", default="validation", help="output directory (default ./validation)")
    v.add_argument("--spheres", default=None,
                   help="spheres per rod for the force comparison (default 2,3,5,9; 2,3 with --quick)")
    v.add_argument("--seeds", type=int, default=2, help="seeds per engine for the same-scene runs (default 2)")
    v.add_argument("--quick", action="store_true", help="small and short: ≤ 120 grains, n = 2,3 unless --spheres, 1 seed, discharge ≤ 1 s")
    v.add_argument("--overwrite", action="store_true", help="rerun runs already finished in OUT_DIR/runs")
    v.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    v.set_defaults(func=_cmd_validate)
