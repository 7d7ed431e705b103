"""Dumps whose grains appear over time (LIGGGHTS ``fix insert/*``): a first frame with 0 atoms, insertion in
waves; the grain set is the union of the ids over all frames (issue #21)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dumphelp import ATOM_NAMES, dump_text  # noqa: E402
from foreign_dumps import LIGGGHTS_BOX_PREAMBLE  # noqa: E402
from refusal import assert_refused  # noqa: E402

from silowf.cli import main as _main  # noqa: E402
from silowf.io import read_trajectory  # noqa: E402

X, Y, Z, RADIUS, MASS = (ATOM_NAMES.index(k) for k in ("x", "y", "z", "radius", "mass"))


def main(argv):
    return _main([str(a) for a in argv])


def _rows(ids, radius, seed):
    """Atom rows of ``ids`` (columns ATOM_NAMES) with the given radii [m] and mass 2500 π d³/6 [kg]."""
    rng = np.random.default_rng(seed)
    n = len(ids)
    radius = np.broadcast_to(np.asarray(radius, float), (n,))
    return np.column_stack([ids, np.ones(n), rng.uniform(-0.5, 0.5, (n, 3)), rng.normal(size=(n, 6)),
                            radius, 2500 * np.pi / 6 * (2 * radius) ** 3])


def _waves(radius_change=None):
    """Frame 0 empty; ids 1-4 inserted by frame 1, ids 5-7 by frame 2 (and grain 2 gone); frame 3 all but 5."""
    r = {i: 0.001 + 0.0001 * i for i in range(1, 8)}
    frames = [(0, np.zeros((0, len(ATOM_NAMES))))]
    for f, ids in enumerate(([3, 1, 4, 2], [7, 1, 3, 4, 6, 5], [1, 2, 3, 4, 6, 7]), start=1):
        rad = [r[i] for i in ids]
        if radius_change is not None and f == 3:
            rad[ids.index(radius_change)] *= 2
        frames.append((1000 * f, _rows(ids, rad, f)))
    return frames, r


def test_a_first_frame_of_zero_atoms_and_grains_inserted_later_parse(tmp_path):
    frames, r = _waves()
    dump = tmp_path / "user.dump"
    dump.write_bytes(dump_text(frames, ATOM_NAMES))
    out = tmp_path / "user.h5"
    assert main(["parse", dump, "--dt", "1e-5", "-o", out]) == 0
    t = read_trajectory(out)
    assert list(t.grains["id"]) == [1, 2, 3, 4, 5, 6, 7]
    present = t.frames["present"]
    assert present.sum(axis=1).tolist() == [len(a) for _, a in frames]
    assert t.frames["step"].tolist() == [0, 1000, 2000, 3000]
    for f, (_, a) in enumerate(frames):
        rows = np.searchsorted(t.grains["id"], a[:, 0].astype(int))
        assert present[f, rows].all()
        assert np.array_equal(t.frames["position"][f, rows], a[:, [X, Y, Z]])
        absent = np.setdiff1d(np.arange(7), rows)
        assert not present[f, absent].any() and np.isnan(t.frames["position"][f, absent]).all()
    # per-grain constants from the frame in which the grain first appears
    assert np.array_equal(t.grains["diameter"], [2 * r[i] for i in range(1, 8)])
    assert np.allclose(t.grains["mass"], [2500 * np.pi / 6 * (2 * r[i]) ** 3 for i in range(1, 8)], rtol=1e-15)
    with h5py.File(out) as h5:  # the grain axis has its final size from the start (one chunk per frame block)
        assert h5["frames/position"].shape == (4, 7, 3)


def test_a_grain_whose_radius_changes_is_refused_naming_id_frame_and_column(tmp_path, capsys):
    frames, _ = _waves(radius_change=6)
    dump = tmp_path / "user.dump"
    dump.write_bytes(dump_text(frames, ATOM_NAMES))
    msg = assert_refused(["parse", dump, "-o", tmp_path / "user.h5"], "grain id 6: radius = 0.0032", capsys,
                         watch=[tmp_path])
    assert "frame 3 (timestep 3000)" in msg and "in frame 2, where it first appears" in msg


def test_a_dump_whose_frames_all_have_zero_atoms_is_refused(tmp_path, capsys):
    dump = tmp_path / "empty.dump"
    dump.write_bytes(dump_text([(0, np.zeros((0, 13))), (100, np.zeros((0, 13)))], ATOM_NAMES))
    assert_refused(["parse", dump, "-o", tmp_path / "e.h5"], "every frame has 0 rows", capsys, watch=[tmp_path])


# A LIGGGHTS deck written here (not by silowf): an empty box dumped from step 0, then two waves of
# polydisperse spheres (fix insert/pack ... insert_every once, two regions) falling onto a primitive floor.
_DECK = LIGGGHTS_BOX_PREAMBLE + """fix floor all wall/gran model hertz tangential history primitive type 1 zplane 0.0
fix pts1 all particletemplate/sphere 15485863 atom_type 1 density constant 2500 radius constant 0.0015
fix pts2 all particletemplate/sphere 15485867 atom_type 1 density constant 2500 radius constant 0.002
fix pdd1 all particledistribution/discrete 32452843 2 pts1 0.5 pts2 0.5
region low block -0.010 0.010 -0.010 0.010 0.002 0.020 units box
region high block -0.010 0.010 -0.010 0.010 0.025 0.043 units box
fix integr all nve/sphere
dump d1 all custom {every} grains.dump id type x y z vx vy vz radius mass
run 1
fix ins1 all insert/pack seed 32452867 distributiontemplate pdd1 insert_every once overlapcheck yes all_in yes &
    particles_in_region {n} region low
run {run1}
unfix ins1
fix ins2 all insert/pack seed 49979687 distributiontemplate pdd1 insert_every once overlapcheck yes all_in yes &
    particles_in_region {n} region high
run {run2}
"""


def _frames_of(path: Path) -> list[tuple[int, np.ndarray]]:
    """(timestep, rows) of every frame of a dump, read with numpy alone."""
    out = []
    for block in path.read_text().split("ITEM: TIMESTEP\n")[1:]:
        lines = block.splitlines()
        n = int(lines[2])
        rows = np.array([[float(v) for v in ln.split()] for ln in lines[len(lines) - n:]]).reshape(n, 10)
        out.append((int(lines[0]), rows))
    return out


@pytest.mark.engine
def test_liggghts_insertion_in_two_waves_parses_and_integrates(tmp_path):
    """A real LIGGGHTS run dumped from step 0 (0 atoms) with two insert/pack waves: every frame's present
    grains are the dump's rows (count = NUMBER OF ATOMS, positions the dump's numbers), and the fields of
    the last frame integrate to the dump's mass sum (≤ 1e-3)."""
    from silowf.engines.liggghts.runtime import command

    (tmp_path / "in.insert").write_text(_DECK.format(every=2000, n=30, run1=3999, run2=6000))
    proc = subprocess.run(command(tmp_path / "in.insert"), cwd=tmp_path, capture_output=True, text=True,
                          timeout=600, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0 and "ERROR" not in proc.stdout, proc.stdout[-2000:]
    dump = tmp_path / "grains.dump"
    frames = _frames_of(dump)
    counts = [len(rows) for _, rows in frames]
    assert counts[0] == 0 and 0 < counts[1] < counts[-1]  # the two waves
    out = tmp_path / "t.h5"
    assert main(["parse", dump, "--dt", "1e-5", "-o", out]) == 0
    t = read_trajectory(out)
    assert t.frames["step"].tolist() == [s for s, _ in frames]
    assert t.frames["present"].sum(axis=1).tolist() == counts
    assert t.n_grains == len(np.unique(np.concatenate([rows[:, 0] for _, rows in frames])))
    for f, (_, rows) in enumerate(frames):
        k = np.searchsorted(t.grains["id"], rows[:, 0].astype(int))
        assert t.frames["present"][f, k].all()
        assert np.array_equal(t.frames["position"][f, k], rows[:, 2:5])  # the dump's numbers, as written
        assert np.array_equal(t.grains["mass"][k], rows[:, 9])
    step, rows = frames[-1]
    fields = tmp_path / "f.h5"
    assert main(["fields", dump, "--dt", "1e-5", "--grid", "xyz", "--times", repr(step * 1e-5), "-o", fields]) == 0
    import cg

    with h5py.File(fields) as f:
        fl = cg.Fields.from_hdf5(f[f"snapshots/{list(f['snapshots'])[0]}"])
    assert float(fl.grid.integrate(fl.density)) == pytest.approx(rows[:, 9].sum(), rel=1e-3)
