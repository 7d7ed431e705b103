"""``silowf fields DUMP…`` on hand-made LAMMPS/LIGGGHTS-style dumps, checked against analytic values."""

from __future__ import annotations

import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from foreign_dumps import LIGGGHTS_BOX_PREAMBLE, lattice, write_dump, write_local  # noqa: E402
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


@pytest.mark.slow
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


# A LIGGGHTS deck written here (not by silowf): polydisperse spheres settling in an open box of two mesh
# walls (bottom, sides) in one fix wall/gran, with compute pair/gran/local and compute wall/gran/local.
_BOX_DECK = LIGGGHTS_BOX_PREAMBLE + """fix bottom all mesh/surface file bottom.stl type 1
fix sides all mesh/surface file sides.stl type 1
fix walls all wall/gran model hertz tangential history mesh n_meshes 2 meshes bottom sides
fix pts1 all particletemplate/sphere 15485863 atom_type 1 density constant 2500 radius constant 0.0015
fix pts2 all particletemplate/sphere 15485867 atom_type 1 density constant 2500 radius constant 0.002
fix pdd1 all particledistribution/discrete 32452843 2 pts1 0.5 pts2 0.5
region ins block -0.010 0.010 -0.010 0.010 0.002 0.038 units box
fix ins all insert/pack seed 32452867 distributiontemplate pdd1 insert_every once overlapcheck yes all_in yes &
    particles_in_region 80 region ins
fix integr all nve/sphere
compute pairs all pair/gran/local id force pos contactPoint
compute wc all wall/gran/local force delta id vel pos
run 1
dump d1 all custom 10000 grains.dump id type x y z vx vy vz radius mass
dump d2 all local 10000 pairs.dump {pairs}
dump d3 all local 10000 walls.dump {walls}
run 29999
"""
_BOX_HALF, _BOX_HEIGHT = 0.012, 0.04  # m


def _stl(path: Path, quads) -> None:
    with open(path, "w") as f:
        f.write("solid wall\n")
        for a, b, c, d in quads:
            for tri in ((a, b, c), (a, c, d)):
                f.write("facet normal 0 0 0\n outer loop\n")
                f.writelines(f"  vertex {x!r} {y!r} {z!r}\n" for x, y, z in tri)
                f.write(" endloop\nendfacet\n")
        f.write("endsolid wall\n")


def _run_box_deck(d: Path) -> None:
    import subprocess

    from silowf.engines.liggghts.runtime import command

    L, H = _BOX_HALF, _BOX_HEIGHT
    c = [(-L, -L), (L, -L), (L, L), (-L, L)]
    _stl(d / "bottom.stl", [[(x, y, 0.0) for x, y in c]])
    _stl(d / "sides.stl", [[(*c[k], 0.0), (*c[(k + 1) % 4], 0.0), (*c[(k + 1) % 4], H), (*c[k], H)]
                           for k in range(4)])
    cols = lambda cid, n: " ".join(f"c_{cid}[{k}]" for k in range(1, n + 1))  # noqa: E731
    # pos id force contactPoint: 6 + 3 + 3 + 3; pos vel id force delta: 6 + 6 + 3 + 3 + 1
    (d / "in.box").write_text(_BOX_DECK.format(pairs=cols("pairs", 15), walls=cols("wc", 19)))
    proc = subprocess.run(command(d / "in.box"), cwd=d, capture_output=True, text=True, timeout=600,
                          stdin=subprocess.DEVNULL)
    assert proc.returncode == 0 and "ERROR" not in proc.stdout, proc.stdout[-2000:]


def _last_entries(path: Path) -> tuple[int, np.ndarray]:
    """(timestep, rows) of the last frame of a dump, read with numpy alone."""
    frame = path.read_text().split("ITEM: TIMESTEP\n")[-1].splitlines()
    n = int(frame[2])
    return int(frame[0]), np.array([[float(v) for v in ln.split()] for ln in frame[len(frame) - n:]])


@pytest.mark.engine
def test_liggghts_wall_contacts_enter_the_contact_stress(tmp_path):
    """A real LIGGGHTS run of a deck written here: the fields of its last frame, from ``--contacts`` and
    ``--wall-contacts`` named by their computes' keywords (given in another order than written), integrate
    to the dumps' own contact virial sum f (x) (r_i - r_j) + sum_walls f (x) (r_i - c) and wall force
    sum f to 1e-3; the wall columns are what LIGGGHTS wrote (overlap = radius - |r_i - c|, the force pushes
    the grain off the wall)."""
    _run_box_deck(tmp_path)
    step, g = _last_entries(tmp_path / "grains.dump")
    _, p = _last_entries(tmp_path / "pairs.dump")
    _, w = _last_entries(tmp_path / "walls.dump")
    radius = dict(zip(g[:, 0].astype(int), g[:, 8]))
    # wall rows: c(0:3) r_i(3:6) v_wall(6:9) v_i(9:12) mesh triangle id_i(12:15) f(15:18) delta(18)
    branch_w = w[:, 3:6] - w[:, 0:3]
    rad = np.array([radius[int(i)] for i in w[:, 14]])
    # to the dump's 6 significant digits of positions ~1e-2 m
    assert np.allclose(rad - np.linalg.norm(branch_w, axis=1), w[:, 18], rtol=0, atol=5e-8)
    assert np.all(np.einsum("ij,ij->i", w[:, 15:18], branch_w) > 0)
    assert set(np.unique(w[:, 12])) == {0.0, 1.0} and len(w) > 20  # both meshes carry grains
    # pair rows: r_i(0:3) r_j(3:6) id_i id_j periodic(6:9) f(9:12) c(12:15); newton off, one rank: each once
    virial = np.einsum("ni,nj->ij", p[:, 9:12], p[:, 0:3] - p[:, 3:6])
    virial += np.einsum("ni,nj->ij", w[:, 15:18], branch_w)
    out = tmp_path / "f.h5"
    assert main(["fields", tmp_path / "grains.dump", "--contacts", tmp_path / "pairs.dump", "--pair-local",
                 "contactPoint force pos id", "--wall-contacts", tmp_path / "walls.dump", "--wall-local",
                 "pos vel id force delta", "--dt", "1e-5", "--grid", "xyz", "--times", repr(step * 1e-5),
                 "-o", out]) == 0
    import cg

    with h5py.File(out) as f:
        fl = cg.Fields.from_hdf5(f[f"snapshots/{list(f['snapshots'])[0]}"])
    assert float(fl.grid.integrate(fl.density)) == pytest.approx(g[:, 9].sum(), rel=1e-3)
    got = fl.grid.integrate(fl.contact_stress)
    assert np.allclose(got, virial, rtol=1e-3, atol=1e-3 * np.abs(virial).max())
    wall_virial = np.einsum("ni,nj->ij", w[:, 15:18], branch_w)
    assert np.abs(wall_virial).max() > 0.1 * np.abs(virial).max()  # the walls' share is no rounding error
    assert np.allclose(fl.grid.integrate(fl.wall_force_density), w[:, 15:18].sum(axis=0), rtol=1e-3,
                       atol=1e-3 * np.abs(w[:, 15:18].sum(axis=0)).max())
