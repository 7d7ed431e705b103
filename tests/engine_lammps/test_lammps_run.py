"""The LAMMPS engine end to end: a small sphere and a small rod scene through ``run_scene`` write the same
run directory as LIGGGHTS (markers, timeseries, dumps in the columns of ``dumps/columns.json``), and the
runner's parsing and discharge analysis work on it unchanged."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("lammps")

from silowf.engines.lammps import LammpsAdapter, lammps_info  # noqa: E402
from silowf.engines.lammps.child import split_blocks  # noqa: E402
from silowf.engines.lammps.deck import render_input  # noqa: E402
from silowf.engines.lammps.raw_dumps import body_rows  # noqa: E402
from silowf.io import DumpReader  # noqa: E402
from silowf.engines.columns import BODY_COLUMNS, CONTACT_COLUMNS, CONTACT_COLUMNS_MS, WALL_CONTACT_COLUMNS  # noqa: E402
from silowf.runner import run_scene  # noqa: E402
from silowf.physics import rod_inertia  # noqa: E402
from silowf.scene import resolve, scene_from_dict  # noqa: E402

TS_HEADER = "# time_s discharged_mass_kg discharged_count basal_force_N n_atoms ke_J"
ALL = ["discharge", "basal_force", "grains", "contacts", "wall_contacts"]


def small_spheres(**over):
    d = {"name": "lmp-spheres", "engine": "lammps", "seed": 7,
         "silo": {"diameter": "9 d*", "orifice_diameter": "5 d*"},
         "grains": {"shape": "sphere", "diameter": "2.4 mm", "count": 150},
         "contact": {"stiffness_factor": 2e4, "friction": 0.5},
         "time": {"dt_fraction": 0.05, "max_settle_time": 1.0, "max_discharge_time": 0.3, "clog_time": 0.3},
         "measure": ALL}
    d.update(over)
    return scene_from_dict(d)


def small_rods(**over):
    d = {"name": "lmp-rods", "engine": "lammps", "seed": 11,
         "silo": {"diameter": "10 d*", "orifice_diameter": "5 d*"},
         "grains": {"shape": "rod", "diameter": "2.4 mm", "aspect_ratio": 2, "spheres_per_rod": 3, "count": 100},
         "contact": {"stiffness_factor": 2e4, "friction": 0.3},
         "time": {"dt_fraction": 0.04, "max_settle_time": 1.0, "max_discharge_time": 0.25, "clog_time": 0.25},
         "measure": ALL}
    d.update(over)
    return scene_from_dict(d)


def test_info_reports_version_and_packages():
    inf = lammps_info()
    assert inf.version_date >= 20250722
    assert {"GRANULAR", "RIGID"} <= set(inf.packages)
    assert not inf.missing_packages and not inf.missing_styles
    assert inf.mpi_library and inf.mpi_library.endswith("libmpi.so.12")


@pytest.mark.parametrize("make", [small_spheres, small_rods], ids=["spheres", "rods"])
def test_input_has_only_numbers_and_blocks(tmp_path, make):
    scene = make(name="zz-unique-name-zz")
    render_input(scene, tmp_path)
    text = (tmp_path / "in.silo").read_text()
    assert "zz-unique-name-zz" not in text
    blocks = split_blocks(text)
    want = ["setup", "measure", "dumps", "open"] + (["rigid"] if scene.grains.shape == "rod" else [])
    assert sorted(blocks) == sorted(want)
    plan = json.loads((tmp_path / "lammps_plan.json").read_text())
    assert plan["n_grains"] == scene.grains.count
    cols = json.loads((tmp_path / "dumps" / "columns.json").read_text())
    assert cols["wall_contacts"] == WALL_CONTACT_COLUMNS
    if scene.grains.shape == "rod":
        mol = (tmp_path / "rod.mol").read_text()
        assert "3 atoms" in mol and "Diameters" in mol and "Masses" in mol


def test_body_rows_rebase_quaternion_onto_rod_axis():
    rng = np.random.default_rng(3)
    q = rng.normal(size=(20, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    k = rng.integers(0, 3, size=20)  # which principal axis has the least inertia (the rod axis)
    inertia = np.full((20, 3), 2.0)
    inertia[np.arange(20), k] = 0.5
    raw = {"mol": np.arange(1, 21), "mass": np.ones(20), **{c: rng.normal(size=20) for c in
           ("x", "y", "z", "vx", "vy", "vz", "omegax", "omegay", "omegaz")},
           "quatw": q[:, 0], "quati": q[:, 1], "quatj": q[:, 2], "quatk": q[:, 3],
           "inertiax": inertia[:, 0], "inertiay": inertia[:, 1], "inertiaz": inertia[:, 2]}
    rows = body_rows(raw)
    assert rows.shape == (20, len(BODY_COLUMNS))
    col = {c: i for i, c in enumerate(BODY_COLUMNS)}
    axis = rows[:, [col["ax"], col["ay"], col["az"]]]
    # the rod axis is the LAMMPS body axis k, rotated by the LAMMPS quaternion
    w, u = q[:, :1], q[:, 1:]
    e = np.eye(3)[k]
    t = 2.0 * np.cross(u, e)
    expect = e + w * t + np.cross(u, t)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", axis, expect)), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(rows[:, [col["qw"], col["qx"], col["qy"], col["qz"]]], axis=1), 1.0)


def _markers(run_dir):
    return [ln.split()[0] + (" " + ln.split()[1] if ln.startswith("SILOWF_PHASE") else "")
            for ln in (run_dir / "engine.log").read_text().splitlines() if ln.startswith("SILOWF_")]


def _frames(path, columns=None):
    with DumpReader(path, columns=columns) as r:
        return list(r)


@pytest.mark.slow
def test_sphere_scene_end_to_end(tmp_path):
    scene = small_spheres()
    run_dir = tmp_path / "run"
    s = run_scene(scene, run_dir, show_progress=False)
    assert s["status"] == "finished" and s["engine"] == "lammps"
    assert s["n_grains_inserted"] == 150
    m = _markers(run_dir)
    assert m[:5] == ["SILOWF_PHASE fill", "SILOWF_PHASE settle", "SILOWF_SETTLED", "SILOWF_PHASE open",
                     "SILOWF_PHASE discharge"]
    assert m[-1] == "SILOWF_DONE"
    for f in ("trajectory.h5", "discharge.csv", "summary.json"):
        assert (run_dir / f).is_file()
    assert not list((run_dir / "raw").glob("*.dump"))

    ts_path = run_dir / "dumps" / "timeseries.txt"
    assert ts_path.read_text().splitlines()[0] == TS_HEADER
    ts = np.loadtxt(ts_path, comments="#", ndmin=2)
    assert ts.shape[1] == 6
    t, count, fb, n_atoms = ts[:, 0], ts[:, 2], ts[:, 3], ts[:, 4]
    assert np.all(np.diff(count) >= 0) and np.all(count == np.round(count))
    assert count[-1] > 10  # it flows
    assert np.all(n_atoms >= 150 - count - 1e-9)
    res = resolve(scene)
    weight = 150 * res.grains.mass_kg * res.gravity_m_per_s2
    t_open = s["open_time_s"]
    settled = fb[(t > t_open - 0.02) & (t <= t_open)]
    assert np.all(settled > 0.2 * weight) and np.all(settled < weight)  # plate carries part of the bed

    grains = _frames(run_dir / "dumps" / "grains.dump")
    assert grains[0].names == ["id", "type", "x", "y", "z", "vx", "vy", "vz", "omegax", "omegay", "omegaz",
                               "radius", "mass"]
    assert np.allclose(grains[0]["mass"], res.grains.mass_kg, rtol=1e-5)

    cols = json.loads((run_dir / "dumps" / "columns.json").read_text())
    assert cols["contacts"] == CONTACT_COLUMNS
    contacts = _frames(run_dir / "dumps" / "contacts.dump", cols["contacts"])
    walls = _frames(run_dir / "dumps" / "wall_contacts.dump", cols["wall_contacts"])
    assert [f.step for f in contacts] == [f.step for f in grains] == [f.step for f in walls]
    c0 = contacts[0]
    assert c0.n > 100
    dx = c0.columns(("x_i", "y_i", "z_i")) - c0.columns(("x_j", "y_j", "z_j"))
    f = c0.columns(("fx", "fy", "fz"))
    assert np.mean(np.einsum("ij,ij->i", f, dx) > 0) > 0.95  # force on i from j pushes i away from j
    mid = 0.5 * (c0.columns(("x_i", "y_i", "z_i")) + c0.columns(("x_j", "y_j", "z_j")))
    np.testing.assert_allclose(c0.columns(("cx", "cy", "cz")), mid, atol=1e-9)  # equal spheres
    # the settled frame: plate (mesh 0) contacts carry the basal force of the timeseries
    w0 = walls[0]
    plate = np.asarray(w0["mesh"]) == 0
    assert np.all(np.abs(np.asarray(w0["cz"])) < 1e-12)
    fz_plate = float(np.sum(np.asarray(w0["fz"])[plate]))
    near = np.abs(t - t_open) < 0.01  # the bed has settled: the force hardly changes
    assert fz_plate == pytest.approx(float(np.mean(fb[near])), rel=0.15)


@pytest.mark.slow
def test_rod_scene_end_to_end(tmp_path):
    scene = small_rods()
    run_dir = tmp_path / "run"
    s = run_scene(scene, run_dir, show_progress=False)
    assert s["status"] == "finished"
    assert s["n_grains_inserted"] == 100
    res = resolve(scene)
    g = res.grains
    cols = json.loads((run_dir / "dumps" / "columns.json").read_text())
    assert cols["bodies"] == BODY_COLUMNS and cols["contacts"] == CONTACT_COLUMNS_MS
    grains = _frames(run_dir / "dumps" / "grains.dump")
    bodies = _frames(run_dir / "dumps" / "bodies.dump", cols["bodies"])
    assert grains[0].names[:2] == ["id", "mol"]
    assert [f.step for f in bodies] == [f.step for f in grains]
    b, a = bodies[0], grains[0]
    assert b.n == 100
    np.testing.assert_allclose(b["mass"], g.mass_kg, rtol=1e-6)
    # axis along the rod's spheres (first → last), quaternion takes the template's x onto it
    order = np.argsort(a["id"])
    pos = a.columns(("x", "y", "z"))[order].reshape(100, 3, 3)
    mol = np.asarray(a["mol"])[order].reshape(100, 3)[:, 0]
    ends = pos[:, 2] - pos[:, 0]
    ends /= np.linalg.norm(ends, axis=1, keepdims=True)
    by_id = np.argsort(b["id"])
    assert np.array_equal(np.asarray(b["id"])[by_id], mol)
    axis = b.columns(("ax", "ay", "az"))[by_id]
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", axis, ends)), 1.0, atol=1e-4)
    np.testing.assert_allclose(b.columns(("x", "y", "z"))[by_id], pos.mean(axis=1), atol=1e-7)  # %g dumps
    # exact spherocylinder inertia in the rigid-body file
    lines = (run_dir / "rigid_bodies.txt").read_text().split("\n")[2:]
    vals = np.array(lines[0].split()[1:], dtype=float)
    tensor = np.array([[vals[4], vals[7], vals[8]], [vals[7], vals[5], vals[9]], [vals[8], vals[9], vals[6]]])
    i_ax, i_perp = rod_inertia(g.diameter_m, g.length_m, g.density_kg_m3)
    np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(tensor)), [i_ax, i_perp, i_perp], rtol=1e-9)
    assert vals[0] == pytest.approx(g.mass_kg, rel=1e-12)
    contacts = _frames(run_dir / "dumps" / "contacts.dump", cols["contacts"])
    c0 = contacts[0]
    assert np.all(np.asarray(c0["body_i"]) != np.asarray(c0["body_j"]))  # no intra-rod pairs
    ts = np.loadtxt(run_dir / "dumps" / "timeseries.txt", comments="#", ndmin=2)
    assert ts[-1, 2] > 0 and np.all(np.diff(ts[:, 2]) >= 0)


def test_engine_refuses_superquadric_rods():
    from silowf.errors import InputError
    scene = scene_from_dict({"engine": "lammps", "grains": {"shape": "rod", "aspect_ratio": 3, "count": 10,
                                                             "representation": "superquadric"}})
    with pytest.raises(InputError, match="multisphere"):
        LammpsAdapter().check(scene, 1)
