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


def _volume_by_quadrature(a1, a2, a3, n1, n2) -> float:
    """8 × the integral over the first octant's xy section of the surface height z(x, y), by SciPy's
    adaptive quadrature (independent of the beta-function formula)."""
    from scipy.integrate import dblquad

    def height(y, x):
        s = (x / a1) ** n2 + (y / a2) ** n2
        return a3 * max(0.0, 1.0 - s ** (n1 / n2)) ** (1.0 / n1)

    v, err = dblquad(height, 0.0, a1, 0.0, lambda x: a2 * max(0.0, 1.0 - (x / a1) ** n2) ** (1.0 / n2),
                     epsabs=0.0, epsrel=1e-10)
    return 8.0 * v


@pytest.mark.parametrize("n1,n2", [(2.0, 2.0), (3.0, 2.0), (8.0, 5.0), (2.5, 12.0)])
def test_superquadric_volume_matches_quadrature(n1, n2):
    from silowf.engines.liggghts.superquadric import superquadric_volume

    a = (1.0e-3, 2.0e-3, 2.5e-3)
    assert superquadric_volume(*a, n1, n2) == pytest.approx(_volume_by_quadrature(*a, n1, n2), rel=1e-7)


def test_superquadric_volume_limits_sphere_and_box():
    from silowf.engines.liggghts.superquadric import superquadric_volume

    a = (1.0e-3, 2.0e-3, 2.5e-3)
    assert superquadric_volume(*a, 2.0, 2.0) == pytest.approx(4.0 / 3.0 * np.pi * np.prod(a), rel=1e-14)
    gaps = [1.0 - superquadric_volume(*a, n, n) / (8.0 * np.prod(a)) for n in (1e2, 1e3, 1e4, 1e6)]
    assert all(g > 0 for g in gaps) and gaps == sorted(gaps, reverse=True) and gaps[-1] < 1e-10  # box: 8 a1 a2 a3
    # a round cylinder (n2 = 2, n1 -> inf): pi a1 a2 2 a3
    assert superquadric_volume(*a, 1e6, 2.0) == pytest.approx(2.0 * np.pi * np.prod(a), rel=1e-10)


def test_mass_from_density_and_the_exact_superquadric_volume(tmp_path):
    frames, _ = _frames()
    keep = [n for n in NAMES if n != "mass"]
    frames = [(s, arr[:, [NAMES.index(n) for n in keep]]) for s, arr in frames]
    from silowf.engines.liggghts.superquadric import superquadric_volume

    v = np.array([superquadric_volume(*HALF_AXES[k], *BLOCKINESS[k]) for k in range(len(HALF_AXES))])
    with h5py.File(_parse(tmp_path, dump_text(frames, keep), "--density", "2500"), "r") as h5:
        np.testing.assert_allclose(h5["grains/volume"][:], v, rtol=1e-14)  # rows in id order 1..4
        np.testing.assert_allclose(h5["grains/mass"][:], 2500.0 * v, rtol=1e-14)
        assert json.loads(h5["grains"].attrs["sources"])["volume"] == "dump"


_SQ_DECK = """atom_style superquadric
atom_modify map array
boundary f f f
newton off
communicate single vel yes
units si
region domain block -0.05 0.05 -0.05 0.05 -0.05 0.05 units box
create_box 1 domain
neighbor 0.002 bin
fix m1 all property/global youngsModulus peratomtype 5.e6
fix m2 all property/global poissonsRatio peratomtype 0.3
fix m3 all property/global coefficientRestitution peratomtypepair 1 0.3
fix m4 all property/global coefficientFriction peratomtypepair 1 0.4
pair_style gran model hertz tangential history surface superquadric
pair_coeff * *
timestep 1e-6
{atoms}
fix integr all nve/superquadric
dump d1 all custom 1 mass.dump id x y z mass shapex shapey shapez blockiness1 blockiness2 quat1 quat2 quat3 quat4
dump d2 all custom 1 shape.dump id x y z shapex shapey shapez blockiness1 blockiness2 quat1 quat2 quat3 quat4
run 0
"""
# half-axes [m] and blockiness (n1, n2): a rod, an ellipsoid, a blocky body with n1 != n2, a near-cube
_SQ_BODIES = [((1e-3, 1e-3, 3e-3), (3, 2)), ((2e-3, 1.5e-3, 1e-3), (2, 2)), ((1e-3, 2e-3, 2.5e-3), (8, 5)),
              ((1.5e-3, 1.5e-3, 1.5e-3), (40, 40))]


@pytest.mark.engine
def test_volume_is_the_one_liggghts_gives_its_mass(tmp_path):
    """The superquadric LIGGGHTS build (``set atom … shape … blockiness … density``) writes mass = ρ V: read
    without the mass column and with --density, silowf's mass is LIGGGHTS' own to its 6 printed digits."""
    import subprocess

    from silowf.engines.liggghts.runtime import command, superquadric_binary

    binary = superquadric_binary()
    if binary is None:
        pytest.skip("no superquadric LIGGGHTS build (silowf engines build-liggghts)")
    lines = []
    for k, (a, n) in enumerate(_SQ_BODIES):
        lines += [f"create_atoms 1 single {0.02 * k - 0.03} 0.0 0.0",
                  f"set atom {k + 1} shape {a[0]} {a[1]} {a[2]} blockiness {n[0]} {n[1]} density 2500"]
    (tmp_path / "in.sq").write_text(_SQ_DECK.format(atoms="\n".join(lines)))
    proc = subprocess.run(command(tmp_path / "in.sq", binary=binary), cwd=tmp_path, capture_output=True,
                          text=True, timeout=300, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0 and "ERROR" not in proc.stdout, proc.stdout[-2000:]
    out = tmp_path / "t.h5"
    assert main(["parse", str(tmp_path / "shape.dump"), "--density", "2500", "--dt", "1e-6", "-o", str(out)]) == 0
    text = (tmp_path / "mass.dump").read_text().splitlines()
    head = text.index(next(ln for ln in text if ln.startswith("ITEM: ATOMS")))
    rows = sorted((int(ln.split()[0]), float(ln.split()[4])) for ln in text[head + 1:head + 1 + len(_SQ_BODIES)])
    with h5py.File(out, "r") as h5:
        np.testing.assert_allclose(h5["grains/mass"][:], [m for _, m in rows], rtol=2e-6)
        np.testing.assert_allclose(h5["grains/volume"][:], np.array([m for _, m in rows]) / 2500.0, rtol=2e-6)
