"""HDF5/XDMF/xarray output, region averages, time averages and the RUN_DIR -> fields pipeline."""
import csv
import json
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest
from scipy.spatial import cKDTree

import cg
from cg.run_fields import compute_run_fields


def _fields(grid, rng=None):
    rng = rng or np.random.default_rng(0)
    n = 40
    pos = rng.uniform(-0.3, 0.3, (n, 3))
    ori = rng.normal(size=(n, 3))
    i = np.arange(n - 1)
    return cg.CoarseGraining(grid, cg.Kernel("gaussian", 0.1, 4.0)).compute(
        pos, rng.normal(size=(n, 3)), np.ones(n), np.full(n, 1e-3), ori,
        cg.Contacts(i, i + 1, rng.normal(size=(n - 1, 3))), time=1.25, source={"run_hash": "abc"})


@pytest.mark.parametrize("grid", [cg.CartesianGrid((-0.8,) * 3, (0.8,) * 3, (8, 9, 10)),
                                  cg.AxisymmetricGrid(0.8, -0.8, 0.8, (8, 12))])
def test_hdf5_roundtrip_and_xdmf(tmp_path, grid):
    f = _fields(grid)
    p = f.to_hdf5(tmp_path / "f.h5")
    with h5py.File(p, "r") as h5:
        assert h5.attrs["kernel"] == "gaussian"
        assert h5.attrs["width_m"] == 0.1 and h5.attrs["cutoff_m"] == pytest.approx(0.4)
        assert h5.attrs["time_s"] == 1.25 and h5.attrs["source_run_hash"] == "abc"
        assert h5.attrs["stress_sign"] == "compressive-positive"
        # XDMF/VTK order: last spatial axis is x (or r)
        assert h5["density"].shape == tuple(reversed(grid.shape))
        assert h5["density"].attrs["unit"] == "kg m^-3"
    g = cg.Fields.from_hdf5(p)
    for name in ("density", "momentum", "orientation", "contact_stress", "kinetic_stress", "shear_rate"):
        assert np.array_equal(getattr(g, name), getattr(f, name))
    assert np.array_equal(g.contact_pressure, f.contact_pressure)
    x = ET.parse(tmp_path / "f.xdmf").getroot()
    names = [a.get("Name") for a in x.iter("Attribute")]
    assert "density" in names and "contact_stress" in names
    topo = next(x.iter("Topology"))
    assert topo.get("Dimensions") == " ".join(str(s) for s in reversed(grid.shape))


def test_to_xarray_or_clear_error():
    f = _fields(cg.AxisymmetricGrid(0.8, -0.8, 0.8, (8, 12)))
    try:
        import xarray  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="xarray"):
            f.to_xarray()
    else:
        ds = f.to_xarray()
        assert ds["density"].dims == ("r", "z")
        assert ds.attrs["kernel"] == "gaussian"


def test_region_average_definitions():
    """Uniform material in the region: <phi> = phi, <vz> = vz, <Ozz> = 1 for vertical rods."""
    a = 0.05  # simple-cubic lattice, kernel width = spacing: phi uniform to ~3e-4
    ax = np.arange(-0.5, 0.5, a) + 0.013
    pos = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), -1).reshape(-1, 3)
    n = len(pos)
    vel = np.tile([0.0, 0.0, -0.4], (n, 1))
    k = cg.Kernel("gaussian", a, 4.0)
    res = cg.orifice_region_average(pos, orifice_diameter=0.4, height=0.1, z_orifice=-0.05, kernel=k,
                                    velocities=vel, masses=np.ones(n), volumes=np.full(n, 0.5 * a ** 3),
                                    orientations=np.tile([0, 0, 1.0], (n, 1)))
    assert res["vz"] == pytest.approx(-0.4, rel=1e-12)
    assert res["Ozz"] == pytest.approx(1.0, rel=1e-12)
    assert res["phi"] == pytest.approx(0.5, rel=1e-3)
    assert res["volume_m3"] == pytest.approx(np.pi * 0.2 ** 2 * 0.1, rel=1e-12)


def test_time_average_labels_and_favre():
    g = cg.AxisymmetricGrid(0.8, -0.8, 0.8, (8, 12))
    a, b = _fields(g, np.random.default_rng(1)), _fields(g, np.random.default_rng(2))
    a.time, b.time = 1.0, 2.0
    av = cg.time_average([a, b])
    assert av.kind == "time_average" and av.time_window == (1.0, 2.0) and av.n_frames == 2
    assert np.allclose(av.density, 0.5 * (a.density + b.density))
    m = av.mask
    assert np.allclose(av.velocity[m], (0.5 * (a.momentum + b.momentum))[m] / av.density[m, None])


def _synthetic_run(tmp_path, frames=6, n=400, rods=True):
    rng = np.random.default_rng(5)
    R, D, L, d = 0.03, 0.012, 0.008, 0.002
    run = tmp_path / "run"
    run.mkdir()
    scene = {"silo": {"diameter_m": 2 * R, "height_m": 0.2, "orifice_diameter_m": D, "base_z_m": 0.0},
             "grains": {"shape": "rod" if rods else "sphere", "length_m": L if rods else d, "diameter_m": d,
                        "d_star_m": 0.003, "density_kg_m3": 1120.0}}
    (run / "scene.resolved.json").write_text(json.dumps(scene))
    r = R * np.sqrt(rng.random(n)) * 0.95
    t = rng.uniform(0, 2 * np.pi, n)
    z0 = rng.uniform(0.002, 0.06, n)
    times = np.linspace(0, 0.5, frames)
    pos = np.zeros((frames, n, 3))
    vel = np.zeros((frames, n, 3))
    for f, tt in enumerate(times):
        vz = -0.1 * np.exp(-(r / D) ** 2)
        pos[f] = np.stack([r * np.cos(t), r * np.sin(t), z0 + vz * tt], -1)
        vel[f, :, 2] = vz
    present = pos[..., 2] > -0.01
    pos[~present] = np.nan
    axis = rng.normal(size=(frames, n, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    mass = np.full(n, 2e-5)
    vol = np.full(n, mass[0] / 1120.0)
    with h5py.File(run / "trajectory.h5", "w") as h5:
        h5.attrs.update(format="silowf-trajectory", format_version=1, scene_hash="deadbeef", engine="synthetic",
                        quaternion_convention="wxyz")
        gr = h5.create_group("grains")
        gr.attrs["shape"] = "rod" if rods else "sphere"
        for name, val, unit in (("id", np.arange(n), "1"), ("mass", mass, "kg"), ("volume", vol, "m^3"),
                                ("length", np.full(n, L if rods else d), "m"), ("diameter", np.full(n, d), "m")):
            gr.create_dataset(name, data=val).attrs["unit"] = unit
        fr = h5.create_group("frames")
        for name, val, unit in (("step", np.arange(frames) * 1000, "1"), ("time", times, "s"),
                                ("position", pos, "m"), ("velocity", vel, "m/s"),
                                ("angular_velocity", np.zeros_like(vel), "rad/s"), ("present", present, "1")):
            fr.create_dataset(name, data=val).attrs["unit"] = unit
        if rods:
            fr.create_dataset("axis", data=axis).attrs["unit"] = "1"
        # contacts: pairs of neighbours, both orders listed for one pair (must be de-duplicated), walls
        rows_i, rows_j, rows_f, rows_c, off = [], [], [], [], [0]
        for f in range(frames):
            ok = np.nonzero(present[f])[0]
            tree = cKDTree(pos[f, ok])
            ii = rng.choice(ok, 300)
            jj = ok[tree.query(pos[f, ii], k=2)[1][:, 1]]  # nearest neighbour
            ii = np.concatenate([ii, [jj[0]], rng.choice(ok, 20)])
            jj = np.concatenate([jj, [ii[0]], -np.ones(20, int)])
            ff = rng.normal(size=(len(ii), 3)) * 1e-3
            cc = np.where(jj[:, None] >= 0, 0.5 * (pos[f, ii] + pos[f, np.maximum(jj, 0)]), pos[f, ii] - [0, 0, d / 2])
            rows_i.append(ii), rows_j.append(jj), rows_f.append(ff), rows_c.append(cc)
            off.append(off[-1] + len(ii))
        c = h5.create_group("contacts")
        c.create_dataset("offset", data=np.array(off)).attrs["unit"] = "1"
        c.create_dataset("i", data=np.concatenate(rows_i)).attrs["unit"] = "1"
        c.create_dataset("j", data=np.concatenate(rows_j)).attrs["unit"] = "1"
        c.create_dataset("force", data=np.concatenate(rows_f)).attrs["unit"] = "N"
        c.create_dataset("contact_point", data=np.concatenate(rows_c)).attrs["unit"] = "m"
    return run


@pytest.mark.slow
@pytest.mark.parametrize("rods", [True, False])
def test_compute_run_fields(tmp_path, rods):
    run = _synthetic_run(tmp_path, rods=rods)
    out = compute_run_fields(run, plot=rods)  # the figure takes ~2 s: draw it once
    assert out == run / "fields.h5"
    assert (run / "fields.xdmf").exists()
    if rods:
        assert (run / "fields_rz.png").stat().st_size > 1000
    with h5py.File(out, "r") as h5:
        assert h5.attrs["source_run_hash"] == "deadbeef"
        L = 0.008 if rods else 0.002
        assert h5.attrs["width_m"] == pytest.approx(L / 4)
        snaps = list(h5.attrs["snapshots"])
        assert snaps == ["bed_80pct", "bed_60pct", "bed_40pct", "bed_20pct"]
        g = h5["snapshots/bed_80pct"]
        assert g.attrs["kind"] == "instantaneous" and "time_s" in g.attrs
        assert g.attrs["bed_height_fraction"] == 0.8
        assert "contact_stress" in g and ("orientation" in g) == rods
    rows = list(csv.DictReader(open(run / "orifice_region.csv")))
    assert list(rows[0]) == ["time_s", "mass_in_silo_kg", "phi", "vz_m_per_s", "Ozz"]
    assert len(rows) == 6
    assert float(rows[0]["vz_m_per_s"]) < 0
    masses = [float(r["mass_in_silo_kg"]) for r in rows]
    assert masses[0] >= masses[-1]
    # time windows give averaged, labelled snapshots
    out2 = compute_run_fields(run, out=tmp_path / "avg.h5", times=[(0.0, 0.2), 0.4], plot=False)
    with h5py.File(out2, "r") as h5:
        assert h5["snapshots/avg_00"].attrs["kind"] == "time_average"
        assert list(h5["snapshots/avg_00"].attrs["time_window_s"]) == [0.0, 0.2]
        assert h5["snapshots/t_01"].attrs["kind"] == "instantaneous"
