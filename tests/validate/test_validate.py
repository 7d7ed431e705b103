"""silowf validate: per-grain force machinery on cases with a known answer, reference-vs-reference
consistency, the same-scene table against the run outputs, the CLI (bad input → 2) and, with LIGGGHTS,
the error decreasing with the number of spheres per rod."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from silowf import validate as V
from silowf.cli import main
from silowf.engines.liggghts.deck import render_deck
from silowf.resolved import ResolvedRecord
from silowf.scene import scene_from_dict

TINY = {
    "name": "val-tiny",
    "engine": "liggghts",
    "seed": 7,
    "silo": {"diameter": "6 d*", "orifice_diameter": "3 d*"},
    "grains": {"shape": "rod", "diameter": "2.4 mm", "aspect_ratio": 2, "density": 1120,
               "representation": "multisphere", "spheres_per_rod": 3, "count": 50},
    "contact": {"stiffness_factor": 2.0e4, "restitution": 0.9, "friction": 0.3},
    "time": {"dt_fraction": 0.04, "max_settle_time": 0.6, "max_discharge_time": 0.6, "clog_time": 0.2,
             "timeseries_interval": 0.002, "dump_interval": 0.01},
    "measure": ["discharge", "basal_force", "grains", "contacts", "wall_contacts"],
}


def _resolved(tmp_path: Path, **grains) -> ResolvedRecord:
    data = json.loads(json.dumps(TINY))
    data["grains"].update(grains)
    plan = render_deck(scene_from_dict(data), tmp_path / "deck")
    return plan.resolved


def _scene_file(tmp_path: Path, **changes) -> Path:
    data = json.loads(json.dumps(TINY))
    for k, v in changes.items():
        d = data
        *head, last = k.split(".")
        for h in head:
            d = d[h]
        d[last] = v
    p = tmp_path / "scene.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def _ligggghts_style_plate_table(centres_x: np.ndarray, y: float, dz: np.ndarray, kn: float) -> V.ContactTable:
    """One sphere–plate contact per sphere with overlap dz > 0: force kn δ up, contact point at the
    middle of the overlap (z = −δ/2), on mesh 0 (the plate), as a LIGGGHTS contact dump would have."""
    k = dz > 0
    n = int(k.sum())
    F = np.zeros((n, 3))
    F[:, 2] = kn * dz[k]
    C = np.column_stack([centres_x[k], np.full(n, y), -dz[k] / 2])
    c = {"i": np.zeros(n, np.int64), "j": np.full(n, -1), "wall": np.ones(n, bool),
         "wall_mesh": np.zeros(n, np.int64), "force": F, "contact_point": C, "atom_i": np.arange(1, n + 1)}
    atoms = {a: np.array([centres_x[k][a - 1], y, 0.0]) for a in range(1, n + 1)}
    for a in atoms:  # sphere centre r − δ above the plate
        atoms[a][2] = 0.0
    return c, atoms


@pytest.mark.parametrize("n", [2, 3, 5])
def test_single_rod_flat_on_plate_known_answer(tmp_path, n):
    """Rod lying flat on the plate with overlap δ: the reference has two vertex contacts (2 kn δ), an
    n-sphere rod has n (n kn δ): force error (n − 2) kn δ / m_p g, no torque on either side, basal
    error 2/n − 1."""
    res = _resolved(tmp_path, spheres_per_rod=n)
    g, kn = res.grains, res.contact.kn_N_per_m
    d, L = g.diameter_m, g.length_m
    mg = g.mass_kg * res.gravity_m_per_s2
    delta = 2e-3 * d
    R = res.silo.diameter_m / 2
    y = 0.5 * (R + res.silo.orifice_diameter_m / 2)  # on the plate ring
    x = np.array([[0.0, y, d / 2 - delta]])
    axis = np.array([[1.0, 0.0, 0.0]])
    xs = np.linspace(-(L - d) / 2, (L - d) / 2, n)
    c, atoms = _ligggghts_style_plate_table(xs, y, np.full(n, delta), kn)
    for a in atoms:
        atoms[a][2] = d / 2 - delta
    table = V.table_from_trajectory(c, V.LIGGGHTS_MESH_KIND, atoms)
    assert np.allclose(table.normal, [0, 0, 1])
    r = V.compare_configuration(res, x, axis, table)
    expected = (n - 2) * kn * delta / mg
    assert r["force"]["max"] == pytest.approx(expected, rel=1e-6, abs=1e-9)
    assert r["force_normal"]["max"] == pytest.approx(expected, rel=1e-6, abs=1e-9)
    assert r["torque"]["max"] < 1e-9
    b = r["basal"]
    assert b["engine_plate_N"] == pytest.approx(n * kn * delta)
    assert b["reference_plate_N"] + b["reference_plug_N"] == pytest.approx(2 * kn * delta, rel=1e-9)
    assert b["rel_error_total"] == pytest.approx(2 / n - 1, abs=1e-9)


def test_tilted_rod_on_one_end_zero_error_and_torque_about_centre(tmp_path):
    """A rod touching the plate with its lower end only: the end sphere of a multisphere rod and the
    spherocylinder's end cap have the same overlap, so force and torque agree exactly — provided both
    torques are taken about the grain centre (the torque itself is large: lever × kn δ)."""
    res = _resolved(tmp_path, spheres_per_rod=3)
    g, kn = res.grains, res.contact.kn_N_per_m
    d, L = g.diameter_m, g.length_m
    mg = g.mass_kg * res.gravity_m_per_s2
    theta = 0.4
    u = np.array([math.cos(theta), 0.0, math.sin(theta)])
    delta = 1e-3 * d
    half = (L - d) / 2
    y = 0.5 * (res.silo.diameter_m / 2 + res.silo.orifice_diameter_m / 2)
    centre = np.array([0.0, y, d / 2 - delta + half * math.sin(theta)])
    spheres = centre + np.outer(np.linspace(-half, half, 3), u)
    dz = d / 2 - spheres[:, 2]
    assert dz[0] == pytest.approx(delta) and np.all(dz[1:] < 0)
    c, atoms = _ligggghts_style_plate_table(spheres[:, 0], y, dz, kn)
    atoms[1] = spheres[0]
    table = V.table_from_trajectory(c, V.LIGGGHTS_MESH_KIND, atoms)
    r = V.compare_configuration(res, centre[None], u[None], table)
    assert r["force"]["max"] < 1e-6
    assert r["torque"]["max"] < 1e-6
    Fe, Te = V.per_grain(table, centre[None])
    assert np.linalg.norm(Te) / (mg * L) == pytest.approx(half * math.cos(theta) * kn * delta / (mg * L), rel=1e-6)
    # a torque about another point (here the sphere centre) would not agree
    Tbad = np.cross(table.contact_point - spheres[0], table.force).sum(0)
    assert np.linalg.norm(Tbad - Te[0]) / (mg * L) > 1e-3


def _settled_reference_packing(res: ResolvedRecord, n: int = 30, steps: int = 15000):
    from silowf.reference import ReferenceEngine, random_fill
    from silowf.engines.reference.child import params_from_resolved

    p, geo = params_from_resolved(res)
    X, A = random_fill(n, p.d, p.L, geo.R_silo, seed=3, z_bottom=p.L / 2, packing=0.3)
    eng = ReferenceEngine(p, X, A, geometry=geo)
    eng.step(steps)
    return p, geo, eng


def test_reference_vs_reference_is_zero(tmp_path):
    """The reference forces written as a trajectory-style contact table and compared with the
    reference on the same configuration: every difference is zero (round-off)."""
    from silowf.reference import evaluate_forces

    res = _resolved(tmp_path)
    p, geo, eng = _settled_reference_packing(res)
    x, a = eng.positions, eng.axes
    F, T, c = evaluate_forces(p, x, a, geometry=geo)
    assert np.sum(np.asarray(c["wall"]) == 0) > 5 and np.sum(np.asarray(c["wall"]) == 2) > 5
    wall = np.asarray(c["j"]) < 0
    traj = {"i": np.asarray(c["i"]), "j": np.asarray(c["j"]), "wall": wall,
            "wall_mesh": np.where(wall, np.asarray(c["wall"]), -1), "force": np.asarray(c["force"]),
            "contact_point": np.asarray(c["contact_point"])}
    table = V.table_from_trajectory(traj, V.REFERENCE_MESH_KIND)
    # the machinery's per-grain sums (all walls) reproduce the engine's own force and torque
    Fs, Ts = V.per_grain(table, x, kinds=(0, 1, 2, 3))
    scale = p.mass * p.g
    assert np.max(np.abs(Fs - F)) / scale < 1e-9
    assert np.max(np.abs(Ts - T)) / (scale * p.L) < 1e-9
    r = V.compare_configuration(res, x, a, table.select(table.kind != V.CYLINDER))
    assert r["force"]["max"] < 1e-9 and r["torque"]["max"] < 1e-9
    assert r["basal"]["rel_error_total"] == pytest.approx(0.0, abs=1e-12)
    assert r["reference_force_mean_over_mg"] > 0.1  # a real packing: nonzero forces compared
    # the sign convention matters: flipping the pair forces gives a large error
    bad = V.ContactTable(table.i, table.j, table.kind, np.where((table.j >= 0)[:, None], -table.force, table.force),
                         table.contact_point)
    assert V.compare_configuration(res, x, a, bad.select(bad.kind != V.CYLINDER))["force"]["max"] > 0.1


def test_valley_depth():
    d = 1.0
    assert V.valley_depth(d, 2.0, 2) == pytest.approx(0.5)
    assert V.valley_depth(d, 2.0, 3) == pytest.approx(0.5 * (1 - math.sqrt(0.75)))
    depths = [V.valley_depth(d, 3.0, n) for n in (3, 5, 9, 17)]
    assert depths[0] == pytest.approx(0.5)  # spheres just touching: the dip reaches the axis
    assert all(b < a for a, b in zip(depths, depths[1:]))
    assert V.valley_depth(d, 3.0, 2) == pytest.approx(0.5)  # a gap between the spheres
    assert V.valley_depth(d, 1.0, 5) == 0.0


def test_compare_runs_spread_logic():
    a = [{"q": 1.0}, {"q": 1.2}]
    b = [{"q": 1.05}, {"q": 1.15}]
    (row,) = V.compare_runs(a, b, ["q"])
    assert row["rel_diff"] == pytest.approx(0.0, abs=1e-12)
    assert row["rel_spread"] == pytest.approx(0.2 / 1.1)
    assert row["resolved"] is False
    (row,) = V.compare_runs(a, [{"q": 2.0}, {"q": 2.1}], ["q"])
    assert row["rel_diff"] == pytest.approx(2.05 / 1.1 - 1) and row["resolved"] is True
    (row,) = V.compare_runs([{"q": 1.0}], [{"q": 2.0}], ["q"])
    assert row["resolved"] is None and row["rel_diff"] == pytest.approx(1.0)


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory):
    from silowf.runner import run_scene

    d = tmp_path_factory.mktemp("refrun") / "run"
    data = json.loads(json.dumps(TINY))
    data["engine"] = "reference"
    data["grains"]["representation"] = "exact"
    run_scene(scene_from_dict(data), d, show_progress=False)
    return d


@pytest.mark.slow
def test_same_scene_table_against_run_outputs(reference_run, tmp_path):
    """Reference vs itself: zero differences; the table's numbers are the run's own outputs."""
    import pandas as pd

    m = V.run_metrics(reference_run)
    s = json.loads((reference_run / "summary.json").read_text())
    assert m["packing_fraction_settled"] == s["packing_fraction_settled"]
    dc = pd.read_csv(reference_run / "discharge.csv")
    t0, t1 = m["steady_window_s"]
    sel = (dc.time_s >= t0) & (dc.time_s <= t1)
    assert m["mean_flow_rate_grains_per_s"] == pytest.approx(dc.flow_rate_grains_per_s[sel].mean())
    assert m["mean_flow_rate_grains_per_s"] > 0
    orr = pd.read_csv(reference_run / "orifice_region.csv")
    osel = (orr.time_s >= t0) & (orr.time_s <= t1)
    assert m["orifice_phi"] == pytest.approx(orr.phi[osel].mean())
    assert 0 < m["orifice_phi"] < 0.8 and m["orifice_vz_m_per_s"] < 0
    rows = V.compare_runs([m, m], [m, m])
    assert all(r["rel_diff"] == 0.0 and r["resolved"] is False for r in rows if r["a_mean"])
    cols = ["quantity", "a_mean", "b_mean", "rel_diff", "resolved"]
    md = V.write_table(rows, cols, tmp_path / "t.csv", tmp_path / "t.md")
    with open(tmp_path / "t.csv") as fh:
        back = list(csv.DictReader(fh))
    assert [r["quantity"] for r in back] == V.SCENE_METRICS
    phi = next(r for r in back if r["quantity"] == "packing_fraction_settled")
    assert float(phi["a_mean"]) == pytest.approx(s["packing_fraction_settled"])
    assert "packing_fraction_settled" in md and (tmp_path / "t.md").read_text() == md


@pytest.mark.slow
def test_same_configuration_on_reference_run(reference_run):
    """The run-directory path on a reference run (mesh column = wall kind): it runs, compares
    nonzero forces, and the cylinder is reported separately."""
    r = V.same_configuration(reference_run, velocities="dumped")
    assert r["n_grains"] > 0 and "force_normal" not in r
    assert r["reference_force_mean_over_mg"] > 0 and math.isfinite(r["force"]["median"])


@pytest.mark.parametrize("args, needle", [
    (["--spheres", "1,3"], "--spheres"),
    (["--spheres", "two"], "--spheres"),
    (["--seeds", "0"], "--seeds"),
])
def test_cli_bad_input_exits_2(tmp_path, capsys, args, needle):
    scene = _scene_file(tmp_path)
    out = tmp_path / "out"
    assert main(["validate", str(scene), "-o", str(out), *args]) == 2
    assert needle in capsys.readouterr().err
    assert not out.exists()


def test_cli_bad_scene_exits_2(tmp_path, capsys):
    out = tmp_path / "out"
    sph = _scene_file(tmp_path, **{"grains.shape": "sphere", "grains.aspect_ratio": None,
                                   "grains.representation": "sphere"})
    assert main(["validate", str(sph), "-o", str(out)]) == 2
    assert main(["validate", str(tmp_path / "missing.yaml"), "-o", str(out)]) == 2
    assert main(["validate", str(_scene_file(tmp_path, **{"contact.friction": 9.0})), "-o", str(out)]) == 2
    assert not out.exists()


@pytest.mark.engine
def test_validate_quick_liggghts(tmp_path, capsys):
    """End to end with LIGGGHTS (--quick): files written, the table printed, the same-configuration
    error falls with the number of spheres per rod, and the tables hold the runs' numbers."""
    scene = _scene_file(tmp_path)
    out = tmp_path / "val"
    assert main(["validate", str(scene), "-o", str(out), "--quick", "--spheres", "2,3,5", "-q"]) == 0
    printed = capsys.readouterr().out
    assert "packing_fraction_settled" in printed and "force_median" in printed
    for f in ("forces.csv", "forces.md", "forces.png", "scene_compare.csv", "scene_compare.md",
              "scene_compare.png", "validation.json"):
        assert (out / f).is_file(), f
    with open(out / "forces.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["spheres_per_rod"]) for r in rows] == [2, 3, 5]
    med = [float(r["force_normal_median"]) for r in rows]
    ov = [float(r["reference_pair_overlap_median_over_d"]) for r in rows]
    assert med[0] > med[1] > med[2] > 0, med
    assert ov[0] > ov[1] > ov[2], ov
    for r in rows:  # reference overlaps are bounded by the valley depth (+ the engine's own overlap)
        assert float(r["reference_pair_overlap_median_over_d"]) <= float(r["valley_depth_over_d"]) + 1e-3
        assert float(r["engine_force_mean"]) < 5  # LIGGGHTS: settled, contact forces of order m_p g
    # each force run is a real settle with its own n, stopped right after opening
    for n in (2, 3, 5):
        res = json.loads((out / "runs" / f"forces-n{n}" / "scene.resolved.json").read_text())
        assert res["grains"]["spheres_per_rod"] == n
    v = json.loads((out / "validation.json").read_text())
    m_lig = V.run_metrics(out / "runs" / "scene-liggghts-seed7")
    m_ref = V.run_metrics(out / "runs" / "scene-reference-seed7")
    with open(out / "scene_compare.csv") as fh:
        table = {r["quantity"]: r for r in csv.DictReader(fh)}
    for k in V.SCENE_METRICS:
        if m_lig.get(k) is None or m_ref.get(k) is None:
            continue
        assert float(table[k]["a_mean"]) == pytest.approx(m_lig[k])
        assert float(table[k]["b_mean"]) == pytest.approx(m_ref[k])
        assert float(table[k]["rel_diff"]) == pytest.approx((m_ref[k] - m_lig[k]) / abs(m_lig[k]))
    assert v["seeds"] == 1 and v["quick"] is True
