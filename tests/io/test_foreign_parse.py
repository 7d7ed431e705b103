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


@pytest.mark.parametrize("run", ["spheres", "rods"])
def test_wall_local_keywords_name_the_columns_as_the_deck_does(tmp_path, run):
    """silowf's decks write ``compute wall/gran/local pos id force``: read as foreign dumps (keywords in
    another order, no columns.json) the wall rows are those of the run-directory conversion."""
    src = DATA.parent / run
    d = src / "dumps"
    grains = [d / "grains.dump"] + ([d / "bodies.dump"] if run == "rods" else [])
    ref = convert_dumps(grains + [d / "wall_contacts.dump"], tmp_path / "ref.h5", columns=d / "columns.json")
    out = tmp_path / "foreign.h5"
    assert main(["parse", *map(str, grains), "--wall-contacts", str(d / "wall_contacts.dump"), "--wall-local",
                 "force id pos", "--dt", "1e-5", "--density", "1120", "-o", str(out)]) == 0
    a, b = read_trajectory(ref), read_trajectory(out)
    assert b.contacts["wall"].all() and b.contacts["wall"].size > 0
    for k in ("offset", "i", "j", "force", "contact_point", "wall_mesh"):
        assert np.array_equal(a.contacts[k], b.contacts[k]), k


def test_wall_local_slots_follow_liggghts_writes():
    """LIGGGHTS 3.8 add_wall_1/add_wall_2: ``pos`` is the contact point then the grain centre, ``id`` is
    mesh, triangle, grain; ``contactPoint`` slots stay unwritten and ``ms_id`` writes the body id into the
    second slot after ``delta`` (inside the contactPoint slots when both are given); heatFlux is last."""
    from silowf.io.foreign import wall_local_names

    assert wall_local_names(("pos", "id", "force"), 12, "w") == [
        "cx", "cy", "cz", "x_i", "y_i", "z_i", "mesh", "triangle", "id_i", "fx", "fy", "fz"]
    names = wall_local_names(("heatFlux", "ms_id", "contactPoint", "delta", "force", "id", "pos"), 19, "w")
    assert names[12:] == ["delta", "unwritten_1", "body_i", "unwritten_3", "unwritten_4", "unwritten_5",
                          "heat_flux"]
    assert wall_local_names(("pos", "id", "force", "ms_id", "history"), 17, "w")[12:] == [
        "history_1", "history_2", "history_3", "unwritten_1", "body_i"]
    assert len(wall_local_names((), 6 + 6 + 3 + 3 + 3 + 3 + 1, "w")) == 25  # defaults, 3 history values


@pytest.mark.bad_input
@pytest.mark.parametrize("args,fragment", [
    (["--wall-local", "pos force"], "needs the keywords pos id force"),
    (["--wall-local", "pos id force delta"], "gives 13 columns, the dump has 12"),
    (["--wall-local", "pos id force ms"], "unknown keyword 'ms'"),
    (["--wall-local", "pos id force", "--wall-columns", "a b"], "give one of them"),
    (["--wall-columns", "id_i fx fy fz"], "--wall-columns names 4 columns, the dump has 12"),
], ids=["missing-id", "count", "unknown", "both", "names"])
def test_bad_wall_column_options_are_refused(tmp_path, capsys, args, fragment):
    from refusal import assert_refused

    d = DATA / "dumps"
    assert_refused(["parse", str(d / "grains.dump"), "--wall-contacts", str(d / "wall_contacts.dump"), *args,
                    "-o", str(tmp_path / "x.h5")], fragment, capsys, watch=[tmp_path])


@pytest.mark.bad_input
def test_wall_local_without_wall_contacts_is_refused(tmp_path, capsys):
    from refusal import assert_refused

    d = DATA / "dumps"
    assert_refused(["parse", str(d / "grains.dump"), "--contacts", str(d / "contacts.dump"), "--wall-local",
                    "pos id force", "-o", str(tmp_path / "x.h5")], "give --wall-contacts", capsys,
                   watch=[tmp_path])
    assert_refused(["parse", str(d / "grains.dump"), "--wall-contacts", str(d / "wall_contacts.dump"), "-o",
                    str(tmp_path / "x.h5")], "--wall-local", capsys, watch=[tmp_path])
