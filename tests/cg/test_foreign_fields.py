"""``silowf fields DUMP…`` on hand-made LAMMPS/LIGGGHTS-style dumps, checked against analytic values."""

from __future__ import annotations

import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from foreign_dumps import lattice, write_dump, write_local  # noqa: E402
from refusal import assert_refused  # noqa: E402

from silowf.cli import main as _main  # noqa: E402


def main(argv):
    return _main([str(a) for a in argv])

A, R, N_SIDE, RHO = 0.004, 0.0015, 8, 2500.0  # lattice spacing, radius [m], sites per side, density [kg/m^3]
NAMES = ["type", "zs", "id", "radius", "xs", "vz", "ys", "vx", "vy"]  # any order, scaled coordinates


def _lattice_dump(path: Path, units: str | None = "si", scale: float = 1.0) -> Path:
    pos = lattice(N_SIDE, A)
    L = N_SIDE * A
    s = pos / L
    n = len(pos)
    cols = {"id": np.arange(1, n + 1), "type": np.ones(n), "xs": s[:, 0], "ys": s[:, 1], "zs": s[:, 2],
            "vx": np.zeros(n), "vy": np.zeros(n), "vz": np.full(n, -0.1 * scale), "radius": np.full(n, R * scale)}
    return write_dump(path, [(0, cols), (100, cols)], NAMES, np.array([[0, L]] * 3) * scale, units=units)


def _snap(path: Path, name: str = "t_00"):
    with h5py.File(path) as f:
        g = f[f"snapshots/{name}"]
        return {k: g[k][()] for k in ("density", "packing_fraction", "velocity")}, dict(f.attrs)


def _mass_integral_xyz(path: Path, name: str = "t_00") -> float:
    import cg

    with h5py.File(path) as f:
        fl = cg.Fields.from_hdf5(f[f"snapshots/{name}"])
    return float(fl.grid.integrate(fl.density))


@pytest.mark.parametrize("units,scale,extra", [("si", 1.0, []), (None, 1.0, []), ("cgs", 100.0, ["--convert-units"])])
def test_lattice_gives_the_analytic_packing_fraction_density_and_mass(tmp_path, units, scale, extra):
    dump = _lattice_dump(tmp_path / "lat.dump", units, scale)
    out = tmp_path / "f.h5"
    assert main(["fields", dump, "-o", out, "--grid", "xyz", "--width", str(A), "--density", str(RHO),
                 "--dt", "1e-5", *extra]) == 0
    s, attrs = _snap(out)
    phi_exact = 4.0 / 3.0 * np.pi * R**3 / A**3
    c = tuple(k // 2 for k in s["packing_fraction"].shape)  # the middle of the lattice, 4 w from its faces
    assert s["packing_fraction"][c] == pytest.approx(phi_exact, rel=1e-3)
    assert s["density"][c] == pytest.approx(RHO * phi_exact, rel=1e-3)
    assert s["velocity"][c][2] == pytest.approx(-0.1, rel=1e-9)
    m_total = N_SIDE**3 * RHO * np.pi / 6.0 * (2 * R) ** 3
    # the bound; the midpoint rule over the hard-cut Gaussian's step at r_c leaves ~7e-5 here
    assert _mass_integral_xyz(out) == pytest.approx(m_total, rel=1e-3)


def test_rz_grid_about_the_given_axis_holds_all_the_mass(tmp_path):
    dump = _lattice_dump(tmp_path / "lat.dump")
    out = tmp_path / "rz.h5"
    L = N_SIDE * A
    assert main(["fields", dump, "-o", out, "--grid", "rz", "--axis", f"{L / 2},{L / 2}", "--width", str(A),
                 "--density", str(RHO), "--times", "0.001", "--dt", "1e-5"]) == 0
    import cg

    with h5py.File(out) as f:
        names = list(f["snapshots"])
        fl = cg.Fields.from_hdf5(f[f"snapshots/{names[0]}"])
    m_total = N_SIDE**3 * RHO * np.pi / 6.0 * (2 * R) ** 3
    assert float(fl.grid.integrate(fl.density)) == pytest.approx(m_total, rel=1e-3)


def _pair_frame(pos, pairs, k_force):
    """pair/gran/local rows for keywords 'pos id force' (written order: pos, id, force), each pair in
    both orders (as with newton off): force on i from j = k (r_i - r_j)."""
    rows = []
    for i, j in pairs:
        for a, b in ((i, j), (j, i)):
            f = k_force * (pos[a] - pos[b])
            rows.append([*pos[a], *pos[b], a + 1, b + 1, 0, *f])
    return np.array(rows)


def test_contact_stress_integrates_to_the_virial_each_pair_once(tmp_path):
    dump = _lattice_dump(tmp_path / "lat.dump")
    pos = lattice(N_SIDE, A)
    rng = np.random.default_rng(4)
    nb = np.argsort(np.linalg.norm(pos[:, None] - pos[None], axis=2), axis=1)[:, 1]  # a neighbour of each
    pairs = sorted({(min(i, int(j)), max(i, int(j))) for i, j in enumerate(nb)})
    rows = _pair_frame(pos, pairs, 50.0)
    rows = rows[rng.permutation(len(rows))]
    local = write_local(tmp_path / "pairs.dump", [(0, rows), (100, rows)], 12)
    out = tmp_path / "c.h5"
    # keywords given in another order than LIGGGHTS writes them: the order written is fixed
    assert main(["fields", dump, "-o", out, "--grid", "xyz", "--width", str(A), "--density", str(RHO),
                 "--contacts", local, "--pair-local", "force id pos", "--dt", "1e-5"]) == 0
    import cg

    with h5py.File(out) as f:
        fl = cg.Fields.from_hdf5(f["snapshots/t_00"])
    virial = sum(np.outer(50.0 * (pos[i] - pos[j]), pos[i] - pos[j]) for i, j in pairs)
    # each pair once although every pair is listed in both orders (counted twice, it would be 2x)
    assert np.allclose(fl.grid.integrate(fl.contact_stress), virial, rtol=1e-3, atol=1e-9 * np.abs(virial).max())


def test_non_si_units_are_refused_unless_converted(tmp_path, capsys):
    for units, frag in (("lj", "ITEM: UNITS lj"), ("cgs", "--convert-units")):
        dump = _lattice_dump(tmp_path / f"{units}.dump", units)
        out = tmp_path / f"{units}.h5"
        assert_refused(["fields", dump, "-o", out, "--grid", "xyz", "--density", str(RHO)], frag, capsys,
                       watch=[tmp_path])


def test_no_mass_and_no_density_is_refused(tmp_path, capsys):
    dump = _lattice_dump(tmp_path / "lat.dump")
    assert_refused(["fields", dump, "-o", tmp_path / "x.h5", "--grid", "xyz"], "--density", capsys,
                   watch=[tmp_path])


def test_wrong_pair_local_keywords_are_refused(tmp_path, capsys):
    dump = _lattice_dump(tmp_path / "lat.dump")
    local = write_local(tmp_path / "pairs.dump", [(0, np.zeros((1, 12))), (100, np.zeros((1, 12)))], 12)
    assert_refused(["fields", dump, "-o", tmp_path / "x.h5", "--density", str(RHO), "--contacts", local,
                    "--pair-local", "pos id"], "the dump has 12", capsys, watch=[tmp_path])
    assert_refused(["fields", dump, "-o", tmp_path / "x.h5", "--density", str(RHO), "--contacts", local,
                    "--pair-local", "pos id forces"], "unknown keyword 'forces'", capsys, watch=[tmp_path])


def test_liggghts_multisphere_dumps_integrate_to_their_own_totals(tmp_path):
    """LIGGGHTS rods (silowf's deck, read as foreign dumps: no scene, no columns.json): the fields of the
    first frame hold the bodies' masstotal and the contact virial sum f (x) (R_i - R_j) over body
    centres, each sphere pair once, to 1e-3."""
    from silowf.io import DumpReader

    d = Path(__file__).resolve().parents[1] / "data" / "liggghts" / "rods" / "dumps"
    dt = 9.83822046594202e-06  # deck.dt_s of that run's scene.resolved.json
    out = tmp_path / "rods.h5"
    with DumpReader(d / "bodies.dump") as rd:
        bf = next(iter(rd.frames()))
    t0 = bf.step * dt
    assert main(["fields", d / "grains.dump", d / "bodies.dump", "--contacts", d / "contacts.dump",
                 "--pair-local", "pos id force contactPoint ms_id", "--dt", repr(dt), "--density", "1120",
                 "--grid", "xyz", "--times", repr(t0), "-o", out]) == 0
    import cg

    with h5py.File(out) as f:
        fl = cg.Fields.from_hdf5(f[f"snapshots/{list(f['snapshots'])[0]}"])
    mass = np.asarray(bf.data["c_body_masstotal"])
    assert float(fl.grid.integrate(fl.density)) == pytest.approx(mass.sum(), rel=1e-3)
    centre = {int(i): np.array([x, y, z]) for i, x, y, z in zip(bf.data["c_body_id_multisphere"],
              bf.data["c_body_xcm[1]"], bf.data["c_body_xcm[2]"], bf.data["c_body_xcm[3]"])}
    with DumpReader(d / "contacts.dump") as rd:
        cf = next(iter(rd.frames()))
    c = cf.columns([f"c_contacts[{k}]" for k in range(1, 18)])
    seen, virial = set(), np.zeros((3, 3))
    for row in c:
        ai, aj, bi, bj = int(row[6]), int(row[7]), int(row[15]), int(row[16])
        if bi < 0 or bj < 0 or (min(ai, aj), max(ai, aj)) in seen:
            continue
        seen.add((min(ai, aj), max(ai, aj)))
        virial += np.outer(row[9:12], centre[bi] - centre[bj])
    got = fl.grid.integrate(fl.contact_stress)
    assert np.allclose(got, virial, rtol=1e-3, atol=1e-3 * np.abs(virial).max())


def test_lammps_property_local_and_pair_local_contacts_without_points(tmp_path):
    """LAMMPS: compute property/local patom1 patom2 + compute pair/local fx fy fz (force on i from j);
    no contact point: the straight branch; a pair written by two ranks is counted once."""
    dump = _lattice_dump(tmp_path / "lat.dump")
    pos = lattice(N_SIDE, A)
    pairs = [(i, i + 1) for i in range(0, 40, 2)]
    rows = np.array([[i + 1, j + 1, *(20.0 * (pos[i] - pos[j]))] for i, j in pairs])
    rows = np.vstack([rows, rows[:5]])  # the first five pairs again (ghost pairs from a second rank)
    local = write_local(tmp_path / "lammps.local", [(0, rows), (100, rows)], 5)
    out = tmp_path / "l.h5"
    assert main(["fields", dump, "-o", out, "--grid", "xyz", "--width", str(A), "--density", str(RHO),
                 "--contacts", local, "--local-columns", "id_i id_j fx fy fz", "--dt", "1e-5"]) == 0
    import cg

    with h5py.File(out) as f:
        fl = cg.Fields.from_hdf5(f["snapshots/t_00"])
    virial = sum(np.outer(20.0 * (pos[i] - pos[j]), pos[i] - pos[j]) for i, j in pairs)
    assert np.allclose(fl.grid.integrate(fl.contact_stress), virial, rtol=1e-3, atol=1e-6 * np.abs(virial).max())
