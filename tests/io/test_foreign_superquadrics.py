"""A LIGGGHTS superquadric ``dump custom`` (one atom per rod, written here, not by silowf's decks) read as rods:
diameter and length from the half-axes, axis and quaternion from LIGGGHTS' own orientation convention."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from dumphelp import dump_text
from silowf.cli import main
from silowf.engines.liggghts.superquadric import quat_rotate

# the columns of a user's deck: dump custom ... shapex shapey shapez quat1 quat2 quat3 quat4 blockiness1 blockiness2
NAMES = ["id", "type", "x", "y", "z", "vx", "vy", "vz", "mass", "radius", "shapex", "shapey", "shapez",
         "quat1", "quat2", "quat3", "quat4", "blockiness1", "blockiness2"]
# three round rods (a1 = a2, n2 = 2) of different sizes, and a flattened body (a1 != a2) that is no rod
HALF_AXES = np.array([[1.0e-3, 1.0e-3, 3.0e-3], [1.5e-3, 1.5e-3, 4.5e-3], [1.2e-3, 1.2e-3, 6.0e-3],
                      [1.0e-3, 2.0e-3, 3.0e-3]])
BLOCKINESS = np.array([[4.0, 2.0], [3.0, 2.0], [6.0, 2.0], [4.0, 2.0]])


def _frames(scale=1.0):
    rng = np.random.default_rng(3)
    n = len(HALF_AXES)
    frames, quats = [], []
    for f in range(3):
        q = rng.normal(size=(n, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        quats.append(q)
        ids = np.array([4, 1, 3, 2])  # rows out of id order
        arr = np.column_stack([ids, np.ones(n), rng.uniform(-0.01, 0.01, (n, 3)) * scale, np.zeros((n, 3)),
                               np.full(n, 1e-5), HALF_AXES[ids - 1, 2] * scale, HALF_AXES[ids - 1] * scale,
                               q[ids - 1], BLOCKINESS[ids - 1]])
        frames.append((1000 * (f + 1), arr))
    return frames, quats


def _parse(tmp_path, text: bytes, *extra):
    dump = tmp_path / "dump.superq"  # not named bodies.*: recognised by its superquadric columns
    dump.write_bytes(text)
    out = tmp_path / "t.h5"
    assert main(["parse", str(dump), "--dt", "1e-5", "-o", str(out), *extra]) == 0
    return out


def test_round_superquadrics_give_rods_with_diameter_length_and_axis(tmp_path):
    frames, quats = _frames()
    with h5py.File(_parse(tmp_path, dump_text(frames, NAMES)), "r") as h5:
        g = h5["grains"]
        assert g.attrs["shape"] == "rod" and g.attrs["representation"] == "superquadric"
        assert list(g["id"][:]) == [1, 2, 3, 4]
        np.testing.assert_allclose(g["diameter"][:3], 2.0 * HALF_AXES[:3, 0], rtol=1e-15)
        np.testing.assert_allclose(g["length"][:3], 2.0 * HALF_AXES[:3, 2], rtol=1e-15)
        assert np.isnan(g["diameter"][3]) and np.isnan(g["length"][3])  # elliptic section: not a rod
        assert json.loads(g.attrs["sources"])["length"] == "dump"
        axis, quat = h5["frames/axis"][:], h5["frames/quaternion"][:]
    for f, q in enumerate(quats):
        for k in range(len(q)):
            # LIGGGHTS' q rotates the local z (the rod axis) onto the lab frame; the trajectory's rotates e_x
            np.testing.assert_allclose(axis[f, k], quat_rotate(tuple(q[k]), (0.0, 0.0, 1.0)), atol=1e-12)
            np.testing.assert_allclose(quat_rotate(tuple(quat[f, k]), (1.0, 0.0, 0.0)), axis[f, k], atol=1e-12)


def test_cgs_half_axes_are_converted_to_metres(tmp_path):
    frames, _ = _frames(scale=100.0)  # cm
    text = dump_text(frames, NAMES).replace(b"ITEM: TIMESTEP\n", b"ITEM: UNITS\ncgs\nITEM: TIMESTEP\n")
    with h5py.File(_parse(tmp_path, text, "--convert-units"), "r") as h5:
        np.testing.assert_allclose(h5["grains/length"][:3], 2.0 * HALF_AXES[:3, 2], rtol=1e-12)
        np.testing.assert_allclose(h5["grains/diameter"][:3], 2.0 * HALF_AXES[:3, 0], rtol=1e-12)


@pytest.mark.parametrize("drop", ["blockiness1", "shapez"])
def test_without_all_superquadric_columns_a_dump_stays_spheres(tmp_path, drop):
    """LAMMPS' ellipsoid ``shapex…`` are diameters and come without blockiness: not read as rods."""
    frames, _ = _frames()
    keep = [i for i, n in enumerate(NAMES) if n != drop]
    text = dump_text([(s, a[:, keep]) for s, a in frames], [NAMES[i] for i in keep])
    with h5py.File(_parse(tmp_path, text), "r") as h5:
        assert h5["grains"].attrs["shape"] == "sphere"
        np.testing.assert_allclose(h5["grains/diameter"][:], 2.0 * HALF_AXES[:, 2])  # 2 × radius


def test_export_of_the_dump_carries_the_glyph_scale(tmp_path):
    frames, _ = _frames()
    dump = tmp_path / "dump.superq"
    dump.write_bytes(dump_text(frames, NAMES))
    assert main(["export", str(dump), "--dt", "1e-5", "--format", "h5md", "-o", str(tmp_path / "out")]) == 0
    with h5py.File(tmp_path / "out" / "particles.h5md", "r") as h5:
        g = h5["particles/grains"]
        np.testing.assert_allclose(g["length"][:3], 2.0 * HALF_AXES[:3, 2], rtol=1e-15)
        np.testing.assert_allclose(g["diameter"][:3], 2.0 * HALF_AXES[:3, 0], rtol=1e-15)
        assert np.isfinite(g["axis/value"][:, :3]).all()
