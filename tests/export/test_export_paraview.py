"""ParaView itself (``pvpython``) opens what ``silowf export`` wrote, and sees what the HDF5 files hold.

One real run (20 exact rods on the reference engine, 6 frames, grains leaving through the orifice) with (r, z)
and Cartesian fields is exported; ``pv_probe.py`` runs under pvpython and reports, per time step, the number
of points, the time values, the arrays and their values. Asserted: the particle XDMF and ``.pvd`` give the
trajectory's frame times, one point per *present* grain (grains that left vanish), its ids, positions, axes and
quaternions bit for bit; the (r, z) fields lie on the x = r, y = 0, z = z plane with v_z vertical and v_θ as
its own scalar; the Cartesian fields are image data on the grid's nodes.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import h5py
import numpy as np
import pytest
from exporthelp import RZ_FIELDS, XYZ_FIELDS, quaternion_rotates_ex

from silowf.cli import main
from silowf.rundir import TRAJECTORY

PVPYTHON = shutil.which("pvpython")
PROBE = Path(__file__).with_name("pv_probe.py")
PARTICLE_ARRAYS = {"id": 1, "radius": 1, "diameter": 1, "length": 1, "mass": 1, "velocity": 3,
                   "angular_velocity": 3, "axis": 3, "quaternion": 4}

pytestmark = [pytest.mark.skipif(PVPYTHON is None, reason="pvpython (ParaView) is not installed"),
              pytest.mark.slow]


@pytest.fixture(scope="module")
def probed(rod_run, tmp_path_factory):
    """(export folder, pvpython's report keyed by file name)."""
    out = tmp_path_factory.mktemp("paraview") / "vis"
    assert main(["export", str(rod_run), "-o", str(out)]) == 0
    names = ["particles.xdmf", "particles.pvd", Path(RZ_FIELDS).stem + ".pvd", Path(XYZ_FIELDS).stem + ".pvd"]
    glyph = f"--glyph={out / 'particles' / 'frame_000005.vtp'}"
    proc = subprocess.run([PVPYTHON, str(PROBE), *(str(out / n) for n in names), glyph], capture_output=True,
                          text=True, timeout=900)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("PVPROBE ")]
    assert proc.returncode == 0 and lines, proc.stderr[-3000:]
    report = json.loads(lines[0].removeprefix("PVPROBE "))
    return out, {k.split("=")[0] if k.startswith("--") else Path(k).name: v for k, v in report.items()}


@pytest.mark.parametrize("name", ["particles.xdmf", "particles.pvd"])
def test_particles_in_paraview_match_the_trajectory(probed, rod_run, name):
    _, report = probed
    r = report[name]
    with h5py.File(rod_run / TRAJECTORY, "r") as f:
        time, present, pos = f["frames/time"][()], f["frames/present"][()], f["frames/position"][()]
        axis, quat, vel = f["frames/axis"][()], f["frames/quaternion"][()], f["frames/velocity"][()]
        ids, diameter, length = f["grains/id"][()], f["grains/diameter"][()], f["grains/length"][()]
    assert r["times"] == time.tolist()  # time values written with 17 digits: exact
    counts = []
    for k, step in enumerate(r["steps"]):
        (block,) = step["blocks"]
        keep = present[k]
        counts.append(block["n_points"])
        assert block["n_points"] == keep.sum()
        assert block["arrays"] == PARTICLE_ARRAYS
        if name == "particles.pvd":  # each .vtp's own time, which VTK reads only with its NumberOfTuples
            assert block["field"]["TimeValue"] == [time[k]]
        v = {a: np.asarray(x) for a, x in block["values"].items()}
        np.testing.assert_array_equal(v["id"], ids[keep])
        np.testing.assert_array_equal(np.asarray(block["points"]), pos[k][keep])
        np.testing.assert_array_equal(v["velocity"], vel[k][keep])
        np.testing.assert_array_equal(v["axis"], axis[k][keep])
        np.testing.assert_array_equal(v["quaternion"], quat[k][keep])
        np.testing.assert_array_equal(v["radius"], 0.5 * diameter[keep])
        np.testing.assert_array_equal(v["length"], length[keep])
        # glyph inputs: unit axes, the scene's aspect ratio L/d = 2 tip to tip, quaternions turning e_x onto the axis
        np.testing.assert_allclose(np.linalg.norm(v["axis"], axis=1), 1.0, atol=1e-12)
        np.testing.assert_allclose(v["length"] / v["diameter"], 2.0, rtol=1e-12)
        np.testing.assert_allclose(quaternion_rotates_ex(v["quaternion"]), v["axis"], atol=1e-9)
        assert np.isfinite(block["points"]).all()
    assert counts[0] == 20 and counts[-1] < counts[0]  # grains that left are dropped, not drawn at NaN


def _snapshots(path: Path) -> list[h5py.Group]:
    f = h5py.File(path, "r")
    groups = [f[f"snapshots/{n}"] for n in f.attrs["snapshots"]]
    return sorted(groups, key=lambda g: float(g.attrs["time_s"]))


def test_rz_fields_in_paraview_lie_on_the_rz_plane_with_in_plane_vectors(probed, rod_run):
    _, report = probed
    r = report[Path(RZ_FIELDS).stem + ".pvd"]
    snaps = _snapshots(rod_run / RZ_FIELDS)
    assert len(snaps) == 2 and r["times"] == [float(g.attrs["time_s"]) for g in snaps]
    for step, g in zip(r["steps"], snaps):
        (block,) = step["blocks"]
        rr, zz = g["grid/r"][()], g["grid/z"][()]
        assert block["class"] == "vtkImageData" and block["dims"] == [rr.size, 1, zz.size]
        assert block["origin"] == pytest.approx([rr[0], 0.0, zz[0]], abs=1e-15)
        dx, _, dz = block["spacing"]
        np.testing.assert_allclose(block["origin"][0] + dx * np.arange(rr.size), rr, rtol=1e-12)
        np.testing.assert_allclose(block["origin"][2] + dz * np.arange(zz.size), zz, rtol=1e-12)
        v = np.asarray(block["values"]["velocity"])
        h = g["velocity"][()].reshape(-1, 3)  # (nz, nr, 3) with components (r, theta, z)
        assert np.abs(h[:, 1]).max() > 0 and np.abs(h[:, 2]).max() > 0  # both components carry something
        np.testing.assert_array_equal(v[:, 0], h[:, 0])  # x = r
        np.testing.assert_array_equal(v[:, 2], h[:, 2])  # ParaView's vertical is v_z ...
        assert not v[:, 1].any()  # ... and v_theta is not drawn in the plane
        np.testing.assert_array_equal(block["values"]["velocity_theta"], h[:, 1])
        np.testing.assert_array_equal(np.asarray(block["values"]["contact_stress"]),
                                      g["contact_stress"][()].reshape(-1, 9))
        np.testing.assert_array_equal(block["values"]["density"], g["density"][()].ravel())
        assert block["arrays"]["orientation"] == 9 and block["arrays"]["mask"] == 1


def test_cartesian_fields_in_paraview_are_image_data_on_the_grid(probed, rod_run):
    _, report = probed
    r = report[Path(XYZ_FIELDS).stem + ".pvd"]
    (g,) = _snapshots(rod_run / XYZ_FIELDS)
    (step,) = r["steps"]
    (block,) = step["blocks"]
    x, y, z = (g[f"grid/{a}"][()] for a in "xyz")
    assert block["dims"] == [x.size, y.size, z.size]
    assert block["origin"] == pytest.approx([x[0], y[0], z[0]], abs=1e-15)
    np.testing.assert_allclose(block["spacing"], [x[1] - x[0], y[1] - y[0], z[1] - z[0]], rtol=1e-12)
    np.testing.assert_array_equal(np.asarray(block["values"]["velocity"]), g["velocity"][()].reshape(-1, 3))
    np.testing.assert_array_equal(block["values"]["packing_fraction"], g["packing_fraction"][()].ravel())
    assert "velocity_theta" not in block["values"]


def test_documented_glyphs_draw_rods_of_their_length_along_their_axis(probed, rod_run):
    """docs/export.md: a Line glyph oriented by ``axis`` and scaled by ``length`` is the rod's tip-to-tip segment
    through its centre; a Sphere glyph scaled by ``diameter`` has the grain's diameter (ParaView's glyph
    geometry is float32: 1e-6 relative)."""
    _, report = probed
    g = report["--glyph"]
    with h5py.File(rod_run / TRAJECTORY, "r") as f:
        keep = f["frames/present"][5]
        pos, axis = f["frames/position"][5][keep], f["frames/axis"][5][keep]
        length, diameter = f["grains/length"][()][keep], f["grains/diameter"][()][keep]
    ends = np.asarray(g["segments"])  # (n, 2, 3), in point order
    assert ends.shape == (keep.sum(), 2, 3)
    seg = ends[:, 1] - ends[:, 0]
    np.testing.assert_allclose(np.linalg.norm(seg, axis=1), length, rtol=1e-6)
    np.testing.assert_allclose(ends.mean(axis=1), pos, atol=1e-8)
    np.testing.assert_allclose(np.abs(np.sum(seg / np.linalg.norm(seg, axis=1)[:, None] * axis, axis=1)), 1.0,
                               atol=1e-6)
    np.testing.assert_allclose(np.asarray(g["sphere_extent"])[:, 2], diameter, rtol=1e-6)  # poles: exact extent
