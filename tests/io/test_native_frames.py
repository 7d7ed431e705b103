"""The native reader's batches of frames (silowf/io/dump_batch.py, silowf/io/native/src/frames.cpp): the same
frames, values, dtypes, errors and warnings as the general per-frame reader on real LIGGGHTS/LAMMPS output and
on every irregular form the scanner hands back, for any thread count and batch size; numbers as float()."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import silowf.io.dump_batch as dump_batch
from dumphelp import ATOM_NAMES, DATA, dump_text, sphere_frames
from silowf.errors import DumpFormatError
from silowf.io import DumpReader, _rows

REAL = sorted(DATA.glob("*/dumps/*.dump"))
LOCAL = {"contacts.dump", "wall_contacts.dump", "bodies.dump"}


def read(path, **kw):
    """Everything a reader gives: each frame's fields and arrays (dtype and bits), the warnings, the error."""
    out = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            with DumpReader(path, **kw) as rd:
                for fr in rd.frames():
                    box = None if fr.box is None else (fr.box.shape, fr.box.tobytes())
                    cols = [(k, fr.data[k].dtype.str, fr.data[k].tobytes()) for k in fr.data]
                    out.append((fr.index, fr.step, fr.kind, fr.n, fr.names, fr.time, fr.units, fr.offset,
                                fr.line, box, cols))
                    assert all(fr.data[k].flags.c_contiguous for k in fr.data)
                out.append(("dropped", rd.dropped))
        except DumpFormatError as exc:
            out.append(("error", str(exc)))
    out.append(("warnings", [str(w.message) for w in caught]))
    return out


def per_frame(monkeypatch, path, **kw):
    with monkeypatch.context() as m:
        m.setattr(dump_batch, "BATCH_BYTES", 0)
        return read(path, **kw)


@pytest.mark.parametrize("path", REAL, ids=lambda p: f"{p.parent.parent.name}/{p.name}")
def test_real_dumps_read_as_by_the_per_frame_reader(monkeypatch, path):
    kw = {"columns": None, "validate": True}
    want = per_frame(monkeypatch, path, **kw)
    assert want[-2][0] == "dropped" and len(want) > 3
    assert read(path, **kw) == want
    with monkeypatch.context() as m:  # one frame per batch, every frame cut into parallel parts
        m.setattr(dump_batch, "BATCH_BYTES", 1)
        m.setattr(dump_batch, "PART_BYTES", 1 << 10)
        assert read(path, **kw) == want
        assert read(path, use_threads=False, **kw) == want


def _frames(nframes=5, n=30, seed=1):
    return sphere_frames(n=n, nframes=nframes, seed=seed)


def _text(frames=None, **kw) -> bytes:
    return dump_text(_frames() if frames is None else frames, ATOM_NAMES, fmt="%g", **kw)


def _edit_frame(text: bytes, frame: int, old: bytes, new: bytes) -> bytes:
    parts = text.split(b"ITEM: TIMESTEP")
    parts[frame + 1] = parts[frame + 1].replace(old, new, 1)
    return b"ITEM: TIMESTEP".join(parts)


def _row(text: bytes, frame: int, row: int) -> bytes:
    part = text.split(b"ITEM: TIMESTEP")[frame + 1]
    return part.split(b"\n")[9 + row] + b"\n"


BASE = _text()
TRICLINIC = BASE.replace(b"ITEM: BOX BOUNDS ff ff ff\n-1 1\n-1 1\n0 2\n",
                         b"ITEM: BOX BOUNDS xy xz yz ff ff ff\n-1 1 0.1\n-1 1 0\n0 2 0.2\n")
CASES = {
    "regular": BASE,
    "crlf": _text(crlf=True),
    "no trailing blank": _text(trailing=False),
    "triclinic box": TRICLINIC,
    "time and units": BASE.replace(b"ITEM: NUMBER", b"ITEM: TIME\n0.0125\nITEM: UNITS\nsi\nITEM: NUMBER"),
    "units change": _edit_frame(BASE.replace(b"ITEM: NUMBER", b"ITEM: UNITS\n SI \nITEM: NUMBER"), 3,
                                b"SI", b"lj"),
    "time in some frames": _edit_frame(BASE, 2, b"ITEM: NUMBER", b"ITEM: TIME\n1.5e-3\nITEM: NUMBER"),
    "box form changes": b"".join([BASE, TRICLINIC.replace(b"TIMESTEP\n1000", b"TIMESTEP\n9000", 1)]),
    "columns change": _edit_frame(BASE, 2, b"radius mass", b"mass radius"),
    "empty frames": dump_text([(0, np.empty((0, 13))), *_frames(2), (7, np.empty((0, 13)))], ATOM_NAMES),
    "lowercase item": BASE.replace(b"ITEM: TIMESTEP\n1100", b"ITEM: timestep\n1100"),
    "unknown item": _edit_frame(BASE, 1, b"ITEM: NUMBER", b"ITEM: ELAPSED\n3 s\nITEM: NUMBER"),
    "blank header line": _edit_frame(BASE, 2, b"ITEM: NUMBER", b"\nITEM: NUMBER"),
    "blank data lines": _edit_frame(BASE, 2, b"ITEM: ATOMS", b"ITEM: ATOMS").replace(b" \n1", b" \n\n  \n1"),
    "items in another order": BASE.replace(b"ITEM: TIMESTEP\n1100\nITEM: NUMBER OF ATOMS\n30\n",
                                           b"ITEM: NUMBER OF ATOMS\n30\nITEM: TIMESTEP\n1100\n"),
    "step with underscore": _edit_frame(BASE, 2, b"1200", b"1_200"),
    "box of inf": _edit_frame(BASE, 3, b"-1 1\n", b"-inf inf\n"),
    "leading blank lines": b"\n\n" + BASE,
    "trailing blanks and nul": BASE + b"\n \n\0\0",
    "last row without newline": BASE[:-1],
    "last row cut short": BASE[:-7],
    "file cut in a header": BASE + b"ITEM: TIM",
    "file cut after a header item": BASE + b"ITEM: TIMESTEP\n99",
    "more rows than announced": _edit_frame(BASE, 2, b"NUMBER OF ATOMS\n30\n", b"NUMBER OF ATOMS\n29\n"),
    "fewer rows than announced": _edit_frame(BASE, 1, b"NUMBER OF ATOMS\n30\n", b"NUMBER OF ATOMS\n31\n"),
    "huge count": _edit_frame(BASE, 2, b"NUMBER OF ATOMS\n30\n", b"NUMBER OF ATOMS\n999999999999\n"),
    "more rows in the last frame": _edit_frame(BASE, 4, b"NUMBER OF ATOMS\n30\n", b"NUMBER OF ATOMS\n29\n"),
    "bad value": _edit_frame(BASE, 3, b" 0.0012 ", b" 0.0O12 "),
    "nan position": _edit_frame(BASE, 2, _row(BASE, 2, 4), b"5 1 nan 0 0 0 0 0 0 0 0 0.0012 8.1e-06 \n"),
    "nan velocity": _edit_frame(BASE, 2, _row(BASE, 2, 4), b"5 1 0 0 0 -nan 0 0 0 0 0 0.0012 8.1e-06 \n"),
    "duplicate id": _edit_frame(BASE, 3, _row(BASE, 3, 7), _row(BASE, 3, 6)),
    "id not integral": _edit_frame(BASE, 1, _row(BASE, 1, 0), b"1.5 1 0 0 0 0 0 0 0 0 0 0.0012 8.1e-06 \n"),
    "type not integral in one frame": _edit_frame(BASE, 2, _row(BASE, 2, 0),
                                                  _row(BASE, 2, 0).replace(b" 1 ", b" 1.5 ", 1)),
    "exponents and signs": BASE.replace(b" 0.0012 ", b" +1.2E-03 ").replace(b"8.1e-06", b"0.0000081"),
}


def test_the_cases_differ():
    assert len(set(CASES.values())) == len(CASES)


@pytest.mark.parametrize("name", sorted(CASES))
@pytest.mark.parametrize("validate", [True, False])
def test_irregular_frames_are_read_as_by_the_per_frame_reader(monkeypatch, tmp_path, name, validate):
    """Whatever the scanner does not take is read by the general reader: the same frames, errors (frame, line)
    and dropped-frame warnings, frames yielded before an error included."""
    path = tmp_path / "d.dump"
    path.write_bytes(CASES[name])
    want = per_frame(monkeypatch, path, validate=validate)
    assert read(path, validate=validate) == want
    with monkeypatch.context() as m:
        m.setattr(dump_batch, "BATCH_BYTES", 1)
        assert read(path, validate=validate) == want


def test_irregular_cases_do_what_they_say(monkeypatch, tmp_path):
    """A few of the cases above, checked for their own outcome (so that the comparison compares something)."""
    def outcome(name):
        path = tmp_path / f"{len(name)}.dump"
        path.write_bytes(CASES[name])
        return read(path)
    err = outcome("duplicate id")[-2]
    assert err[0] == "error" and "frame 3 (timestep 1300), line " in err[1] and "duplicate atom id" in err[1]
    assert len(outcome("duplicate id")) == 3 + 2  # frames 0-2, then the error and the warnings
    assert [f[6] for f in outcome("units change")[:5]] == ["si", "si", "si", "lj", "si"]
    assert outcome("triclinic box")[0][9][0] == (3, 3)
    assert [f[5] for f in outcome("time in some frames")[:5]] == [None, None, 1.5e-3, None, None]
    assert "dropping truncated last frame 4" in outcome("last row cut short")[-1][1][0]
    dtypes = {k: d for k, d, _ in outcome("type not integral in one frame")[1][10]}
    assert dtypes["type"] == "<i8" and dtypes["id"] == "<i8"
    assert {k: d for k, d, _ in outcome("type not integral in one frame")[2][10]}["type"] == "<f8"


def test_local_dumps_with_column_names(monkeypatch):
    """``dump local`` entries renamed by ``columns`` (and a wrong count refused naming the first frame)."""
    import json

    path = DATA / "rods" / "dumps" / "contacts.dump"
    names = json.loads((path.parent / "columns.json").read_text())["contacts"]
    want = per_frame(monkeypatch, path, columns=names)
    assert read(path, columns=names) == want
    assert want[0][4] == names
    bad = read(path, columns=names[:-1])
    assert bad[0][0] == "error" and "frame 0" in bad[0][1] and bad == per_frame(monkeypatch, path, columns=names[:-1])


def test_scan_returns_the_batch(tmp_path):
    """The C++ call itself: frames taken, offsets, values as float(), the stop at the first irregular frame."""
    text = CASES["lowercase item"]
    out = _rows.scan(text, 0, 1 << 20, 1, 1 << 20)
    stop, columns, units, box_cols, steps, counts, starts, times, boxes, data = out
    assert steps == [1000] and counts == [30] and box_cols == 2 and units is None and times == [None]
    assert columns == "ATOMS " + " ".join(ATOM_NAMES)
    assert text[stop:].startswith(b"ITEM: timestep")
    assert text[starts[0] - 1:starts[0]] == b"\n" and boxes == [-1.0, 1.0, -1.0, 1.0, 0.0, 2.0]
    first = text[starts[0]:stop].decode().split("\n")
    assert data.shape == (13, 30)
    assert np.array_equal(data[:, 0], [float(v) for v in first[0].split()])
    assert _rows.scan(text, stop, 1 << 20, 1, 1 << 20)[4] == []  # nothing regular at the lowercase item
    later = _rows.scan(text, text.index(b"ITEM: TIMESTEP\n1200"), 1 << 20, 4, 64)
    assert later[4] == [1200, 1300, 1400] and later[0] == len(text) and later[9].shape == (13, 90)


@pytest.mark.parametrize("fmt", ["%g", "%.3g", "%.9g", "%.16g", "%.17g", "%.16e", "%.6e", "%f", "%.0f"])
def test_numbers_as_float_on_a_large_sample(fmt):
    """Values as the engines write them (%g, %.Ng, %e, %f; exponents to +-308, negatives, subnormals, integers,
    nan and inf) come back as Python's float() reads the same text, through the row parser and the scanner."""
    rng = np.random.default_rng(abs(hash(fmt)) % 2**32)
    n = 20_000
    vals = np.concatenate([
        rng.uniform(-1, 1, n) * 10.0 ** rng.integers(-30, 30, n),
        rng.uniform(-1, 1, n) * 10.0 ** rng.integers(-308, 308, n),
        rng.integers(-10**6, 10**6, n).astype(float),
        rng.standard_normal(n // 10) * 5e-324,
        [np.nan, -np.nan, np.inf, -np.inf, 0.0, -0.0, 2.0**53, 2.0**53 + 2, 1.5e308],  # (1.8e+308, %.2g of the largest, is refused)
    ])
    rng.shuffle(vals)
    vals = vals[: len(vals) // 4 * 4]
    toks = [fmt % v for v in vals]
    text = "".join(" ".join(toks[i:i + 4]) + " \n" for i in range(0, len(toks), 4)).encode()
    want = np.array([float(t) for t in toks]).reshape(-1, 4)
    rows = _rows.parse(text, 4, 1).T
    assert np.array_equal(rows, want, equal_nan=True)
    assert np.array_equal(np.signbit(rows), np.signbit(want))
    header = b"ITEM: TIMESTEP\n1\nITEM: NUMBER OF ENTRIES\n%d\nITEM: ENTRIES a b c d\n" % want.shape[0]
    scanned = _rows.scan(header + text, 0, 1 << 30, 1, 1 << 20)[9]
    assert np.array_equal(scanned.T, want, equal_nan=True) and np.array_equal(np.signbit(scanned.T), np.signbit(want))


@pytest.mark.parametrize("tok", ["0.0125", "-3.5e-05", "1.0000000000000000e+00", "12345678901234567890e-25",
                                 "7"])
def test_header_times_as_float(tok):
    text = b"ITEM: TIMESTEP\n5\nITEM: TIME\n%s\nITEM: NUMBER OF ATOMS\n1\nITEM: ATOMS id\n1\n" % tok.encode()
    assert _rows.scan(text, 0, 1 << 20, 1, 1 << 20)[7] == [float(tok)]


@pytest.mark.parametrize("tok", ["inf", "nan", "1_0", "0x10", "1e", "--1", ""])
def test_header_values_outside_the_decimal_grammar_are_left_to_the_general_reader(tok):
    text = b"ITEM: TIMESTEP\n5\nITEM: TIME\n%s\nITEM: NUMBER OF ATOMS\n1\nITEM: ATOMS id\n1\n" % tok.encode()
    assert _rows.scan(text, 0, 1 << 20, 1, 1 << 20)[4] == []
