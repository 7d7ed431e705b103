"""``silowf export DUMP… -o DIR``: particles straight from LIGGGHTS/LAMMPS dumps that silowf did not write.

The dumps are real LIGGGHTS output (``tests/data/liggghts``: 300 spheres; 250 multisphere rods with their
``compute multisphere`` bodies dump, read as foreign dumps, without the deck's ``columns.json``) and hand-made
LAMMPS-style dumps (``tests/foreign_dumps.py``: scaled coordinates, ``ITEM: TIME``, two per-rank files). The
dumps are read back here by a plain text parser of their own, independent of silowf's reader, and the export
is read with h5py (``particles.h5``, ``particles.h5md``) and, where installed, ParaView's ``pvpython``.
"""

from __future__ import annotations

import functools
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from exporthelp import DATA

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from foreign_dumps import lattice, write_dump  # noqa: E402
from refusal import assert_refused, snapshot  # noqa: E402

import silowf  # noqa: E402
from silowf.cli import main  # noqa: E402
from silowf.errors import InputError  # noqa: E402
from silowf.export import exporter  # noqa: E402
from silowf.io import DumpOptions  # noqa: E402

SPHERES = DATA / "spheres" / "dumps" / "grains.dump"
RODS = DATA / "rods" / "dumps"
PVPYTHON = shutil.which("pvpython")
PROBE = Path(__file__).with_name("pv_probe.py")


def read_text_dump(path: Path) -> list[dict]:
    """Each frame of a dump as {"step", "time" (or None), "names", "rows" (n, k) float array}."""
    frames = []
    for chunk in path.read_text().split("ITEM: TIMESTEP\n")[1:]:
        lines = chunk.splitlines()
        head = next(k for k, ln in enumerate(lines) if ln.startswith(("ITEM: ATOMS", "ITEM: ENTRIES")))
        n = int(lines[lines.index(next(ln for ln in lines if ln.startswith("ITEM: NUMBER OF"))) + 1])
        frames.append({"step": int(lines[0]), "names": lines[head].split()[2:],
                       "rows": np.array([[float(v) for v in ln.split()] for ln in lines[head + 1:head + 1 + n]])})
    return frames


def columns(frame: dict, *names: str) -> np.ndarray:
    """Columns of ``frame`` in the order of its ``id`` column (the first named ``id`` or ``…id_multisphere``)."""
    idc = next(k for k, c in enumerate(frame["names"]) if c == "id" or c.endswith("id_multisphere"))
    order = np.argsort(frame["rows"][:, idc], kind="stable")
    return np.column_stack([frame["rows"][order, frame["names"].index(c)] for c in names])


def dt_of_spheres() -> float:
    return json.loads((DATA / "spheres" / "scene.resolved.json").read_text())["deck"]["dt_s"]


def test_liggghts_sphere_dump_exports_its_counts_positions_and_times(tmp_path):
    dt = dt_of_spheres()
    out = tmp_path / "vis"
    assert main(["export", str(SPHERES), "-o", str(out), "--dt", repr(dt), "--format", "xdmf",
                 "--format", "h5md"]) == 0
    dump = read_text_dump(SPHERES)
    with h5py.File(out / "particles.h5", "r") as h5:
        assert h5.attrs["source"] == str(SPHERES.resolve())
        groups = [h5["frames"][k] for k in sorted(h5["frames"])]
        assert len(groups) == len(dump) == 2
        for g, fr in zip(groups, dump):
            assert g["position"].shape == (fr["rows"].shape[0], 3)  # every atom of the frame, once
            np.testing.assert_array_equal(g["id"][()], columns(fr, "id")[:, 0])
            np.testing.assert_array_equal(g["position"][()], columns(fr, "x", "y", "z"))
            np.testing.assert_array_equal(g["velocity"][()], columns(fr, "vx", "vy", "vz"))
            np.testing.assert_array_equal(g["radius"][()], columns(fr, "radius")[:, 0])
            assert g.attrs["step"] == fr["step"] and g.attrs["time_s"] == fr["step"] * dt
    with h5py.File(out / "particles.h5md", "r") as h5:
        pos = h5["particles/grains/position"]
        np.testing.assert_array_equal(pos["step"][()], [fr["step"] for fr in dump])
        np.testing.assert_array_equal(pos["time"][()], [fr["step"] * dt for fr in dump])
        np.testing.assert_array_equal(pos["value"][1], columns(dump[1], "x", "y", "z"))
    assert not [p for p in os.listdir(tmp_path) if p.endswith("-tmp")]  # the temporary trajectory is gone


def test_liggghts_multisphere_rods_export_with_axis_length_and_quaternion(tmp_path):
    out = tmp_path / "rods"
    assert main(["export", str(RODS / "grains.dump"), str(RODS / "bodies.dump"), "-o", str(out),
                 "--format", "xdmf"]) == 0
    bodies, atoms = read_text_dump(RODS / "bodies.dump"), read_text_dump(RODS / "grains.dump")
    with h5py.File(out / "particles.h5", "r") as h5:
        g = h5["frames/000000"]
        fr = bodies[0]
        assert g["position"].shape[0] == fr["rows"].shape[0] == 250
        np.testing.assert_array_equal(g["position"][()], columns(fr, "c_body_xcm[1]", "c_body_xcm[2]",
                                                                 "c_body_xcm[3]"))
        ex = columns(fr, "c_body_ex_space[1]", "c_body_ex_space[2]", "c_body_ex_space[3]")
        np.testing.assert_allclose(g["axis"][()], ex / np.linalg.norm(ex, axis=1, keepdims=True), atol=1e-12)
        q = columns(fr, *(f"c_body_quat[{k}]" for k in range(1, 5)))
        np.testing.assert_allclose(g["quaternion"][()], q / np.linalg.norm(q, axis=1, keepdims=True), atol=1e-12)
        # the glyph length: tip to tip along the axis, from the body's spheres in the atom dump (3 per rod)
        a = atoms[0]
        mol = a["rows"][:, a["names"].index("mol")]
        xyz = a["rows"][:, [a["names"].index(c) for c in ("x", "y", "z")]]
        r = a["rows"][:, a["names"].index("radius")]
        ids = g["id"][()]
        for k in range(0, 250, 25):
            mine = mol == ids[k]
            along = (xyz[mine] - g["position"][k]) @ g["axis"][k]
            assert g["length"][k] == pytest.approx(np.ptp(along) + 2 * r[mine][0], rel=1e-4)


def test_rod_axis_comes_from_the_quaternion_when_the_bodies_dump_has_no_ex_space(tmp_path):
    """``ex_space`` left out of the bodies dump: the exported axis is R(q) e_x, which is LIGGGHTS' ex_space."""
    lines = []
    for ln in (RODS / "bodies.dump").read_text().splitlines():
        parts = ln.split()
        if ln.startswith("ITEM: ENTRIES"):
            ln = " ".join(p for p in parts if not p.startswith("c_body_ex_space"))
        elif len(parts) == 18:  # an entry: its three ex_space values are the last columns
            ln = " ".join(parts[:15])
        lines.append(ln)
    bodies = tmp_path / "in" / "bodies.dump"
    bodies.parent.mkdir()
    bodies.write_text("\n".join(lines) + "\n")
    out = tmp_path / "rods"
    assert main(["export", str(RODS / "grains.dump"), str(bodies), "-o", str(out), "--format", "h5md",
                 "--format", "vtp"]) == 0
    fr = read_text_dump(RODS / "bodies.dump")[1]
    ex = columns(fr, "c_body_ex_space[1]", "c_body_ex_space[2]", "c_body_ex_space[3]")
    with h5py.File(out / "particles.h5md", "r") as h5:
        axis = h5["particles/grains/axis/value"][1]
    np.testing.assert_allclose(axis, ex, atol=1e-5)  # the dump's 6 printed digits


def test_scaled_rank_files_with_item_time_export_the_unscaled_positions_and_times(tmp_path):
    """Two per-rank LAMMPS files, ``xs ys zs`` with ``ITEM: TIME``, mass from --density and the radius."""
    pos = lattice(4, 1e-3, z0=2e-3)
    box = np.array([[0.0, 4e-3], [0.0, 4e-3], [0.0, 8e-3]])
    n = pos.shape[0]
    ids = np.arange(1, n + 1)
    moved = [pos, pos + [0.0, 0.0, -1e-3]]
    times = [0.25, 0.5]
    files = []
    for rank in range(2):
        part = slice(rank, None, 2)
        frames = [(1000 * (k + 1), {"id": ids[part], "type": np.ones(n)[part],
                                    **{s: (p[part, c] - box[c, 0]) / (box[c, 1] - box[c, 0])
                                       for c, s in enumerate(("xs", "ys", "zs"))},
                                    "radius": np.full(n, 4e-4)[part]}) for k, p in enumerate(moved)]
        files.append(write_dump(tmp_path / f"dump.{rank}.txt", frames, ["id", "type", "xs", "ys", "zs", "radius"], box,
                                times=times))
    out = tmp_path / "vis"
    assert main(["export", *map(str, files), "-o", str(out), "--density", "2500", "--format", "xdmf"]) == 0
    with h5py.File(out / "particles.h5", "r") as h5:
        for k, p in enumerate(moved):
            g = h5[f"frames/{k:06d}"]
            assert g.attrs["time_s"] == times[k] and g["position"].shape == (n, 3)
            np.testing.assert_array_equal(g["id"][()], ids)
            np.testing.assert_allclose(g["position"][()], p, rtol=0, atol=1e-15)
            np.testing.assert_allclose(g["mass"][()], 2500 * np.pi / 6 * 8e-4 ** 3, rtol=1e-12)


def test_progress_lines_of_both_stages_with_eta(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(exporter, "FrameProgress",
                        functools.partial(exporter.FrameProgress, delay_s=0.0, interval_s=0.0, min_bytes=0))
    monkeypatch.setattr(exporter, "CountProgress",
                        functools.partial(exporter.CountProgress, delay_s=0.0, interval_s=0.0, min_total_s=0.0))
    assert main(["export", str(SPHERES), "-o", str(tmp_path / "vis"), "--format", "xdmf", "--format", "vtp",
                 "--format", "h5md"]) == 0
    err = capsys.readouterr().err.splitlines()
    read = [ln for ln in err if ln.startswith("export [1/2 read dumps]: file 1/1, ")]
    write = [ln for ln in err if ln.startswith("export [2/2 write]: frame ")]
    # no rate from one frame (opening the file is not reading it); then bytes per second since the first frame
    assert len(read) == 2 and read[0].endswith("– MB/s, ETA n/a") and read[1].endswith(" s")
    # 2 frames × 3 formats, each counted once written; the last line: all done, nothing left
    assert [ln.split(",")[0].split()[-1] for ln in write] == [f"{k}/6" for k in range(1, 7)]
    assert write[-1].endswith("ETA 0 s")


@pytest.mark.bad_input
def test_a_dump_without_coordinates_is_refused_naming_the_file(tmp_path, capsys):
    n = 8
    dump = write_dump(tmp_path / "nocoords.dump", [(0, {"id": np.arange(1, n + 1), "type": np.ones(n),
                                                       "vx": np.zeros(n), "radius": np.full(n, 1e-3)})],
                      ["id", "type", "vx", "radius"], [[0, 1], [0, 1], [0, 1]])
    msg = assert_refused(["export", dump, "-o", tmp_path / "vis"], str(dump), capsys, watch=[tmp_path])
    assert "x, y, z" in msg


@pytest.mark.bad_input
def test_dump_options_and_mixed_sources_are_refused(tmp_path, capsys):
    traj = tmp_path / "t.h5"
    assert main(["parse", str(SPHERES), "-o", str(traj)]) == 0
    cases = [([DATA / "spheres", "--dt", "1e-5"], "--dt applies to dump files"),
             ([traj, "--density", "1000"], "--density applies to dump files"),
             ([SPHERES, traj], "an HDF5 file among dump files"),
             ([SPHERES, DATA / "spheres"], "a directory among dump files"),
             ([SPHERES, tmp_path / "nope.dump"], "nope.dump: no such run directory or file"),
             ([SPHERES, "--contacts", DATA / "spheres" / "dumps" / "contacts.dump"],
              "unrecognized arguments: --contacts")]
    for argv, says in cases:
        assert_refused(["export", *argv, "-o", tmp_path / "vis"], says, capsys, watch=[tmp_path])


@pytest.mark.bad_input
def test_a_users_file_in_the_output_folder_is_not_touched(tmp_path, capsys):
    out = tmp_path / "vis"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert_refused(["export", SPHERES, "-o", out], "not empty and not a folder silowf export wrote", capsys,
                   watch=[tmp_path])
    # an earlier export of the dumps, then a file of the user's added: refused too, both untouched
    (out / "notes.txt").unlink()
    assert main(["export", str(SPHERES), "-o", str(out), "--format", "vtp"]) == 0
    (out / "particles" / "mine.vtp").write_text("mine")
    before = snapshot([tmp_path])
    assert_refused(["export", SPHERES, "-o", out], "holds files silowf export did not write: particles/mine.vtp",
                   capsys, watch=[tmp_path])
    assert snapshot([tmp_path]) == before


@pytest.mark.slow
@pytest.mark.skipif(PVPYTHON is None, reason="pvpython (ParaView) is not installed")
def test_paraview_opens_the_export_of_a_liggghts_dump(tmp_path):
    dt = dt_of_spheres()
    out = tmp_path / "vis"
    assert main(["export", str(SPHERES), "-o", str(out), "--dt", repr(dt)]) == 0
    names = ["particles.xdmf", "particles.pvd"]
    proc = subprocess.run([PVPYTHON, str(PROBE), *(str(out / n) for n in names)], capture_output=True, text=True,
                          timeout=900)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("PVPROBE ")]
    assert proc.returncode == 0 and lines, proc.stderr[-3000:]
    report = {Path(k).name: v for k, v in json.loads(lines[0].removeprefix("PVPROBE ")).items()}
    dump = read_text_dump(SPHERES)
    for name in names:
        r = report[name]
        assert r["times"] == [fr["step"] * dt for fr in dump]
        for step, fr in zip(r["steps"], dump):
            (block,) = step["blocks"]
            assert block["n_points"] == fr["rows"].shape[0]
            np.testing.assert_array_equal(np.asarray(block["points"]), columns(fr, "x", "y", "z"))
            np.testing.assert_array_equal(np.asarray(block["values"]["id"]), columns(fr, "id")[:, 0])


def test_python_api_exports_dumps_and_refuses_a_run_directory(tmp_path):
    dt = dt_of_spheres()
    r = silowf.export_dumps([SPHERES], tmp_path / "vis", formats=["vtp"], frames="1",
                            options=DumpOptions(dt_s=dt))
    dump = read_text_dump(SPHERES)
    assert r.frames == (1,) and r.timed and r.times_s == (dump[1]["step"] * dt,)
    assert r.points == (dump[1]["rows"].shape[0],) and all(f.is_file() for f in r.files)
    assert not silowf.export_dumps(SPHERES, tmp_path / "untimed", formats=["vtp"]).timed  # no ITEM: TIME, no dt
    with pytest.raises(InputError, match="give it to export_for_paraview"):
        silowf.export_dumps(DATA / "spheres", tmp_path / "run")
