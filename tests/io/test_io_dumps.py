"""Text dump reader: real LIGGGHTS output, column order, whitespace, truncation, corruption."""

from __future__ import annotations

import json
import re
import warnings

import numpy as np
import pytest
from hypothesis import example, HealthCheck, given, settings
from hypothesis import strategies as st

from dumphelp import ATOM_NAMES, DATA, dump_text, sphere_frames
from silowf.errors import DumpFormatError
from silowf.io import DumpReader, TruncatedFrameWarning, iter_dump_frames, read_timeseries


def frames_of(path, columns=None, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedFrameWarning)
        return list(iter_dump_frames(path, columns, **kw))


# ---------------------------------------------------------------- real engine output
def test_real_liggghts_atom_dump():
    fr = frames_of(DATA / "rods" / "dumps" / "grains.dump")
    assert len(fr) == 2
    f0 = fr[0]
    assert f0.step == 22353 and f0.kind == "atoms" and f0.n == 750
    assert f0.names == ["id", "mol", "type", "x", "y", "z", "vx", "vy", "vz", "omegax", "omegay",
                        "omegaz", "radius", "mass"]
    # first data row of the file (with its trailing space)
    assert f0["id"][0] == 1 and f0["mol"][0] == 1
    assert f0["id"].dtype == np.int64
    np.testing.assert_array_equal(
        [f0["x"][0], f0["y"][0], f0["z"][0], f0["mass"][0]],
        [0.0140676, -0.00259753, 0.00344055, 3.24273e-05],
    )
    assert f0.box.shape == (3, 2) and f0.box[2, 1] == pytest.approx(0.103822)
    assert fr[1].step == 22363


def test_real_liggghts_local_dump_named_by_columns_json():
    d = DATA / "rods" / "dumps"
    cols = json.loads((d / "columns.json").read_text())
    fr = frames_of(d / "bodies.dump", cols["bodies"])
    assert [f.n for f in fr] == [250, 250]
    f0 = fr[0]
    assert f0.kind == "entries" and f0.names == cols["bodies"]
    assert f0["id"][0] == 1
    np.testing.assert_allclose([f0["qw"][0], f0["ax"][0]], [0.763025, 0.248531])
    q = f0.columns(["qw", "qx", "qy", "qz"])
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=5e-6)
    # without the column list the names stay c_ID[k]
    raw = frames_of(d / "bodies.dump")
    assert raw[0].names[0] == "c_body_id_multisphere"


def test_column_list_length_mismatch_is_an_error():
    d = DATA / "rods" / "dumps"
    with pytest.raises(DumpFormatError, match="columns"):
        frames_of(d / "bodies.dump", ["id", "x", "y"])


# ---------------------------------------------------------------- layout variants
def test_any_column_order(write_dump):
    frames = sphere_frames()
    a = frames_of(write_dump("a.dump", frames))
    perm = [4, 0, 12, 2, 7, 1, 3, 11, 5, 6, 8, 10, 9]
    names = [ATOM_NAMES[k] for k in perm]
    b = frames_of(write_dump("b.dump", [(s, arr[:, perm]) for s, arr in frames], names))
    assert len(a) == len(b) == 4
    for fa, fb in zip(a, b):
        for k in ATOM_NAMES:
            np.testing.assert_array_equal(fa[k], fb[k])


@pytest.mark.parametrize("trailing", [True, False])
@pytest.mark.parametrize("crlf", [True, False])
def test_trailing_space_and_crlf(write_dump, trailing, crlf):
    frames = sphere_frames(n=7, nframes=3)
    fr = frames_of(write_dump("x.dump", frames, trailing=trailing, crlf=crlf))
    assert len(fr) == 3
    for (step, arr), f in zip(frames, fr):
        assert f.step == step
        np.testing.assert_array_equal(f.columns(ATOM_NAMES), arr)


def test_extra_columns_kept(write_dump):
    names = ATOM_NAMES + ["c_foo", "f_bar[2]"]
    frames = [(s, np.column_stack([a, np.arange(len(a)), -np.arange(len(a))]))
              for s, a in sphere_frames(n=5, nframes=2)]
    fr = frames_of(write_dump("x.dump", frames, names))
    np.testing.assert_array_equal(fr[1]["f_bar[2]"], -np.arange(5))


def test_zero_atom_frames_middle_and_end(write_dump):
    frames = sphere_frames(n=6, nframes=2)
    empty = np.empty((0, len(ATOM_NAMES)))
    frames = [frames[0], (1100, empty), frames[1], (1300, empty)]
    fr = frames_of(write_dump("x.dump", frames))
    assert [f.n for f in fr] == [6, 0, 6, 0]
    assert fr[1]["x"].shape == (0,)


def test_blank_trailing_lines(tmp_path):
    frames = sphere_frames(n=5, nframes=3)
    p = tmp_path / "x.dump"
    p.write_bytes(dump_text(frames, ATOM_NAMES) + b"\n\n  \n\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fr = list(iter_dump_frames(p))
    assert len(fr) == 3 and fr[-1].n == 5


def test_units_and_time_items(tmp_path):
    text = dump_text(sphere_frames(n=3, nframes=2), ATOM_NAMES).decode()
    text = text.replace("ITEM: TIMESTEP\n1000\n", "ITEM: UNITS\nsi\nITEM: TIME\n0.25\nITEM: TIMESTEP\n1000\n")
    p = tmp_path / "x.dump"
    p.write_text(text)
    fr = frames_of(p)
    assert fr[0].time == 0.25 and fr[1].time is None and fr[0].step == 1000


def test_irregular_whitespace_is_accepted(tmp_path):
    text = dump_text(sphere_frames(n=4, nframes=2), ATOM_NAMES).decode()
    lines = text.split("\n")
    lines[9] = lines[9].replace(" ", "   \t", 2)  # first data row of frame 0
    p = tmp_path / "x.dump"
    p.write_text("\n".join(lines))
    fr = frames_of(p)
    np.testing.assert_array_equal(fr[0].columns(ATOM_NAMES), sphere_frames(n=4, nframes=2)[0][1])


@pytest.mark.parametrize("batch_bytes", [1, 300, 1 << 22])
def test_batching_gives_identical_frames(write_dump, batch_bytes):
    frames = sphere_frames(n=11, nframes=9, leave=1)
    fr = frames_of(write_dump("x.dump", frames), batch_bytes=batch_bytes)
    assert [f.step for f in fr] == [s for s, _ in frames]
    for (_, arr), f in zip(frames, fr):
        np.testing.assert_array_equal(f.columns(ATOM_NAMES), arr)


# ---------------------------------------------------------------- truncation
def _truncate_tests(write_dump, cut_back):
    frames = sphere_frames(n=6, nframes=3)
    p = write_dump("x.dump", frames)
    data = p.read_bytes()
    p.write_bytes(data[: len(data) - cut_back])
    with pytest.warns(TruncatedFrameWarning, match="frame 2"):
        rd = DumpReader(p)
        fr = list(rd.frames())
    assert [f.step for f in fr] == [1000, 1100]
    assert len(rd.dropped) == 1 and rd.dropped[0]["frame"] == 2
    rd.close()


@pytest.mark.parametrize("cut_back", [3, 60, 200])
def test_truncated_last_frame_rows(write_dump, cut_back):
    _truncate_tests(write_dump, cut_back)


def test_truncated_last_frame_header(write_dump):
    frames = sphere_frames(n=6, nframes=3)
    p = write_dump("x.dump", frames)
    data = p.read_bytes()
    start = data.rfind(b"ITEM: TIMESTEP")
    for end in (start + 5, start + 16, data.find(b"ITEM: BOX", start) + 3,
                data.find(b"ITEM: ATOMS", start) + 20):
        p.write_bytes(data[:end])
        with pytest.warns(TruncatedFrameWarning):
            fr = list(iter_dump_frames(p))
        assert len(fr) == 2


def test_last_frame_with_header_only_is_truncated(write_dump):
    frames = sphere_frames(n=6, nframes=3)
    p = write_dump("x.dump", frames)
    data = p.read_bytes()
    atoms_line_end = data.find(b"\n", data.rfind(b"ITEM: ATOMS")) + 1
    p.write_bytes(data[:atoms_line_end])
    with pytest.warns(TruncatedFrameWarning, match="0 of 6 rows"):
        assert len(list(iter_dump_frames(p))) == 2


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(frac=st.floats(0.0, 1.0, exclude_max=True))
@example(frac=0.001953125)  # cut inside the last frame's 'ITEM: TIMESTEP' line
def test_any_cut_in_last_frame_never_raises(tmp_path, frac):
    frames = sphere_frames(n=5, nframes=3, seed=3)
    data = dump_text(frames, ATOM_NAMES)
    start = data.rfind(b"ITEM: TIMESTEP")
    cut = start + int(frac * (len(data) - start))
    p = tmp_path / "cut.dump"
    p.write_bytes(data[:cut])
    fr = frames_of(p)
    assert len(fr) in (2, 3)
    for (_, arr), f in zip(frames, fr):
        np.testing.assert_array_equal(f.columns(ATOM_NAMES), arr)


# ---------------------------------------------------------------- corruption in the middle
def _line_of(data: bytes, needle: bytes, start_at: bytes = b"") -> int:
    pos = data.find(needle, data.find(start_at) if start_at else 0)
    return data[:pos].count(b"\n") + 1


def _corrupt(write_dump, edit):
    frames = sphere_frames(n=6, nframes=3)
    p = write_dump("bad.dump", frames)
    data = p.read_bytes()
    new, line = edit(data)
    p.write_bytes(new)
    return p, line


def _third_row_of_frame1(data: bytes):
    f1 = data.find(b"ITEM: TIMESTEP\n1100")
    a = data.find(b"ITEM: ATOMS", f1)
    a = data.find(b"\n", a) + 1
    for _ in range(2):
        a = data.find(b"\n", a) + 1
    b = data.find(b"\n", a)
    return a, b, data[:a].count(b"\n") + 1


@pytest.mark.parametrize("what, pattern", [
    ("missing value", r"expected 13 values, found 12"),
    ("extra value", r"expected 13 values, found 14"),
    ("non-numeric", r"non-numeric value 'abc'"),
    ("nan position", r"non-finite position x"),
    ("inf position", r"non-finite position z"),
    ("minus nan", r"non-finite position x"),
    ("id zero", r"id out of range: id = 0"),
    ("id fractional", r"id out of range: id = 2.5"),
    ("duplicate id", r"duplicate atom id"),
])
def test_corrupt_row_names_file_frame_and_line(write_dump, what, pattern):
    def edit(data):
        a, b, line = _third_row_of_frame1(data)
        row = data[a:b].decode().split()
        if what == "missing value":
            row = row[:-1]
        elif what == "extra value":
            row = row + ["1"]
        elif what == "non-numeric":
            row[5] = "abc"
        elif what == "nan position":
            row[2] = "nan"
        elif what == "inf position":
            row[4] = "inf"
        elif what == "minus nan":
            row[2] = "-nan"
        elif what == "id zero":
            row[0] = "0"
        elif what == "id fractional":
            row[0] = "2.5"
        elif what == "duplicate id":
            first = data[data.find(b"\n", data.find(b"ITEM: ATOMS", data.find(b"1100"))) + 1:]
            row[0] = first.split(b" ", 1)[0].decode()
        return data[:a] + (" ".join(row) + " ").encode() + data[b:], line

    p, line = _corrupt(write_dump, edit)
    with pytest.raises(DumpFormatError) as ei:
        frames_of(p)
    msg = str(ei.value)
    assert str(p) in msg
    assert "frame 1 (timestep 1100)" in msg
    assert re.search(pattern, msg), msg
    assert f"line {line}:" in msg, (msg, line)


def test_row_count_mismatch_in_middle(write_dump):
    def edit(data):
        return data.replace(b"ITEM: NUMBER OF ATOMS\n6", b"ITEM: NUMBER OF ATOMS\n7", 2).replace(
            b"ITEM: NUMBER OF ATOMS\n7", b"ITEM: NUMBER OF ATOMS\n6", 1), _line_of(data, b"ITEM: ATOMS", b"1100") + 1

    p, line = _corrupt(write_dump, edit)
    with pytest.raises(DumpFormatError, match=r"frame 1 \(timestep 1100\).*NUMBER OF ATOMS is 7 but the frame has 6 rows"):
        frames_of(p)


def test_more_rows_than_announced_in_last_frame_is_an_error(write_dump):
    frames = sphere_frames(n=6, nframes=3)
    p = write_dump("x.dump", frames)
    data = p.read_bytes()
    k = data.rfind(b"ITEM: NUMBER OF ATOMS\n6")
    p.write_bytes(data[:k] + b"ITEM: NUMBER OF ATOMS\n5" + data[k + 23:])
    with pytest.raises(DumpFormatError, match="NUMBER OF ATOMS is 5 but the frame has 6 rows"):
        frames_of(p)


def test_bad_header_value(write_dump):
    frames = sphere_frames(n=3, nframes=3)
    p = write_dump("x.dump", frames)
    data = p.read_bytes().replace(b"TIMESTEP\n1100", b"TIMESTEP\n11x0")
    p.write_bytes(data)
    with pytest.raises(DumpFormatError, match=r"frame 1, line \d+: bad value '11x0'"):
        frames_of(p)


@pytest.mark.parametrize("content, pattern", [
    (b"", "empty file"),
    (b"# time_s mass\n0 1\n", "not a LAMMPS/LIGGGHTS text dump"),
    (b"\x89HDF\r\n\x1a\n\0\0\0\0", "binary data"),
    (b"\n\n\n", "blank lines"),
])
def test_not_a_dump(tmp_path, content, pattern):
    p = tmp_path / "x.dump"
    p.write_bytes(content)
    with pytest.raises(DumpFormatError, match=pattern):
        frames_of(p)


def test_missing_file(tmp_path):
    with pytest.raises(DumpFormatError, match="cannot open"):
        frames_of(tmp_path / "nope.dump")


# ---------------------------------------------------------------- time series
def test_read_timeseries_real_and_partial_tail(tmp_path):
    ts = read_timeseries(DATA / "rods" / "dumps" / "timeseries.txt")
    assert list(ts) == ["time_s", "discharged_mass_kg", "discharged_count", "basal_force_N",
                        "n_atoms", "ke_J"]
    assert ts["time_s"].shape == (199,) and ts["n_atoms"][0] == 750
    p = tmp_path / "ts.txt"
    p.write_text("# a b\n1 2\n3 4\n5")
    assert read_timeseries(p)["b"].tolist() == [2.0, 4.0]
    p.write_text("# a b\n1 2\n3 x\n5 6\n")
    with pytest.raises(DumpFormatError, match="line 3"):
        read_timeseries(p)


def test_large_frames_with_guessed_ends(tmp_path, monkeypatch):
    """The skip-ahead search for the end of large frames is verified by the parser: frames
    much shorter than their first rows suggest, and corrupt rows, are still handled exactly."""
    monkeypatch.setattr(DumpReader, "_GUESS_MIN_ROWS", 10)
    rng = np.random.default_rng(5)
    frames = []
    for f in range(4):
        arr = np.column_stack([np.arange(1, 41), np.ones(40), rng.normal(size=(40, 11))])
        if f == 1:
            arr[:, 2:] = 0.5  # short rows: the next header is far before the guess
        if f == 2:
            arr[:64, 2:] = np.round(arr[:64, 2:])  # rows of varying length
        frames.append((10 * f, arr))
    p = tmp_path / "big.dump"
    p.write_bytes(dump_text(frames, ATOM_NAMES))
    fr = frames_of(p)
    assert [f.step for f in fr] == [0, 10, 20, 30]
    for (_, arr), f in zip(frames, fr):
        np.testing.assert_array_equal(f.columns(ATOM_NAMES), arr)
    data = p.read_bytes()
    k = data.find(b"ITEM: TIMESTEP\n20")
    row = data.find(b"\n", data.find(b"ITEM: ATOMS", k)) + 1
    p.write_bytes(data[:row] + b"x" + data[row + 1:])
    with pytest.raises(DumpFormatError, match=r"frame 2 \(timestep 20\), line \d+: non-numeric"):
        frames_of(p)
