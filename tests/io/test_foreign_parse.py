"""``silowf parse DUMP… --contacts … --pair-local …`` on LIGGGHTS output read as a foreign dump."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from silowf.cli import main
from silowf.io import convert_dumps, read_trajectory

DATA = Path(__file__).resolve().parents[1] / "data" / "liggghts" / "spheres"


def test_pair_local_keywords_name_the_columns_as_the_deck_does(tmp_path):
    d = DATA / "dumps"
    ref = convert_dumps([d / "grains.dump", d / "contacts.dump"], tmp_path / "ref.h5", columns=d / "columns.json")
    dt = json.loads((DATA / "scene.resolved.json").read_text())["deck"]["dt_s"]
    out = tmp_path / "foreign.h5"
    # the deck's keywords, given in another order: LIGGGHTS writes pos, id, force, contactPoint whatever the order
    assert main(["parse", str(d / "grains.dump"), "--contacts", str(d / "contacts.dump"), "--pair-local",
                 "contactPoint force id pos", "--dt", repr(dt), "-o", str(out)]) == 0
    a, b = read_trajectory(ref), read_trajectory(out)
    assert np.array_equal(a.contacts["offset"], b.contacts["offset"])
    assert np.array_equal(a.contacts["force"], b.contacts["force"])
    assert np.array_equal(a.contacts["contact_point"], b.contacts["contact_point"])
    assert np.allclose(b.frames["time"], b.frames["step"] * dt)
    assert np.array_equal(a.frames["position"], b.frames["position"], equal_nan=True)


def test_rank_files_are_joined_into_the_frames_of_one_dump(tmp_path):
    d = DATA / "dumps"
    text = (d / "grains.dump").read_text().split("ITEM: TIMESTEP")[1:3]
    ranks = [[], []]
    for fr in text:
        head, rows = fr.split("ITEM: ATOMS")
        lines = rows.strip("\n").split("\n")
        cols, data = lines[0], lines[1:]
        for r in range(2):
            part = data[r::2]
            h = head.replace(f"NUMBER OF ATOMS\n{len(data)}\n", f"NUMBER OF ATOMS\n{len(part)}\n")
            ranks[r].append("ITEM: TIMESTEP" + h + "ITEM: ATOMS" + cols + "\n" + "\n".join(part) + "\n")
    files = []
    for r in range(2):
        p = tmp_path / f"grains.{r}.dump"
        p.write_text("".join(ranks[r]))
        files.append(p)
    whole = tmp_path / "grains.dump"
    whole.write_text("ITEM: TIMESTEP" + "ITEM: TIMESTEP".join(text))
    a = read_trajectory(convert_dumps([whole], tmp_path / "a.h5"))
    b = read_trajectory(convert_dumps(files, tmp_path / "b.h5"))
    assert np.array_equal(a.frames["position"], b.frames["position"], equal_nan=True)
    assert b.n_frames == 2


def test_triclinic_scaled_coordinates_are_unscaled_with_the_tilt():
    from silowf.io.dump_frame import DumpFrame
    from silowf.io.foreign import unscale

    # cell: a = (2, 0, 0), b = (0.5, 3, 0), c = (0.25, 0.4, 4) from the origin; LAMMPS writes the bounding box
    xy, xz, yz = 0.5, 0.25, 0.4
    box = np.array([[0.0 + min(0, xy, xz, xy + xz), 2.0 + max(0, xy, xz, xy + xz), xy],
                    [0.0 + min(0, yz), 3.0 + max(0, yz), xz],
                    [0.0, 4.0, yz]])
    s = np.array([[0.5, 0.5, 0.5], [1.0, 0.0, 0.0], [0.0, 1.0, 1.0]])
    fr = DumpFrame("t", 0, 0, "atoms", 3, ["xs", "ys", "zs"], {"xs": s[:, 0], "ys": s[:, 1], "zs": s[:, 2]}, box=box)
    unscale(fr)
    cell = np.array([[2.0, 0, 0], [xy, 3.0, 0], [xz, yz, 4.0]])
    assert np.allclose(fr.columns(("x", "y", "z")), s @ cell)


def test_progress_lines_name_files_frames_rate_and_eta(tmp_path):
    import io

    from silowf.io import iter_dump_frames
    from silowf.io.frame_progress import FrameProgress

    d = DATA / "dumps"
    buf = io.StringIO()
    prog = FrameProgress("parse", [d / "grains.dump"], stream=buf, delay_s=0.0, interval_s=0.0, min_bytes=0)
    for fr in iter_dump_frames(d / "grains.dump"):
        prog(fr)
    lines = buf.getvalue().splitlines()
    assert len(lines) == prog.frames > 1
    assert lines[-1].startswith(f"parse: file 1/1, {prog.frames} frames, ") and "MB/s, ETA" in lines[-1]


@pytest.mark.parametrize("other", ["pandas", "pyarrow"])
def test_the_row_parsers_read_the_same_numbers(other):
    """silowf's native parser against pandas' and pyarrow's C readers on real LIGGGHTS dumps."""
    if other == "pyarrow":
        pytest.importorskip("pyarrow")
    from silowf.io import DumpReader

    paths = sorted((DATA.parent).glob("*/dumps/*.dump"))
    assert paths
    for p in paths:
        with DumpReader(p, engine="native") as a, DumpReader(p, engine=other) as b:
            for fa, fb in zip(a.frames(), b.frames(), strict=True):
                assert fa.names == fb.names
                for k in fa.names:
                    assert np.array_equal(fa.data[k], fb.data[k], equal_nan=True), (p, k)
