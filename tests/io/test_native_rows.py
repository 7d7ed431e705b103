"""silowf's native row parser (silowf/io/native): the numbers Python's float() reads, the same for every thread
count, and refusals that name the block's line."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from silowf.io import _rows
from silowf.io.dump_rows import parse_rows

finite = st.floats(allow_nan=False, allow_infinity=True, width=64)


def _text(rows, sep=" ", trailing=" ", eol="\n", fmt=repr) -> bytes:
    return "".join(sep.join(fmt(v) for v in r) + trailing + eol for r in rows).encode()


@settings(max_examples=60, deadline=None)
@given(st.lists(st.lists(finite, min_size=4, max_size=4), min_size=0, max_size=40),
       st.sampled_from([" ", "\t", "  "]), st.sampled_from(["", " "]), st.sampled_from(["\n", "\r\n"]))
def test_round_trip_of_repr_values(rows, sep, trailing, eol):
    """Every float64 written with repr (shortest round-trip form) comes back bit for bit."""
    out = parse_rows(_text(rows, sep, trailing, eol), 4, trailing == " ", engine="native")
    assert out.shape == (len(rows), 4)
    assert np.array_equal(out, np.array(rows, dtype=float).reshape(-1, 4))


def test_engine_spellings_and_forms():
    """%g output of LIGGGHTS/LAMMPS: exponents, -nan/nan/inf, a leading '+', integers; like float()."""
    toks = ["1e+05", "-2.5E-3", "-nan", "nan", "NaN", "inf", "-inf", "+3.5", "42", "0.000120", "-0", ".5"]
    data = (" ".join(toks) + " \n").encode()
    out = parse_rows(data, len(toks), True, engine="native")[0]
    want = np.array([float(t) for t in toks])
    assert np.array_equal(out, want, equal_nan=True)
    assert np.signbit(out[10])


def test_blank_lines_are_skipped_and_columns_are_contiguous():
    data = b"\n1 2 3\n  \n4 5 6\n\n7 8 9"  # no final newline
    out = parse_rows(data, 3, False, engine="native")
    assert np.array_equal(out, [[1, 2, 3], [4, 5, 6], [7, 8, 9]])
    assert out[:, 1].flags.c_contiguous


@pytest.mark.parametrize("data, line, what", [
    (b"1 2 3\n4 5\n", 2, "expected 3 values, found 2"),
    (b"1 2 3\n4 5 6\n7 8 9 10\n", 3, "more than 3 values"),
    (b"1 2 3\n4 x 6\n", 2, "non-numeric value"),
    (b"1 2 3,\n", 1, "non-numeric value"),
    (b"1 2 1e999\n", 1, "value out of the float64 range"),
])
def test_refusals_name_the_line_of_the_block(data, line, what):
    with pytest.raises(ValueError, match=f"line {line} of the block: {what}"):
        _rows.parse(data, 3, 1)


@pytest.mark.parametrize("threads", [1, 2, 3, 7])
def test_parallel_parts_give_the_serial_result(threads):
    """A block cut into parts at newlines (blank lines inside parts, an error in the last part) gives the
    one-thread array, and the earliest bad line of the block is the one named."""
    rng = np.random.default_rng(7)
    rows = rng.normal(size=(5000, 6)) * 10.0 ** rng.integers(-8, 8, size=(5000, 6))
    lines = [" ".join(f"{v:g}" for v in r) + " " for r in rows]
    for i in range(0, 5000, 97):
        lines[i] += "\n"  # blank lines scattered through every part
    data = ("\n".join(lines) + "\n").encode()
    serial = _rows.parse(data, 6, 1)
    assert serial.shape == (6, 5000)
    assert np.array_equal(_rows.parse(data, 6, threads), serial)
    want = np.array([[float(f"{v:g}") for v in r] for r in rows])
    assert np.array_equal(serial.T, want)
    cut = data.index(b"\n", len(data) // 3) + 1  # a line boundary in the first part
    bad = data[:cut] + b"1 2\n" + data[cut:]
    bad_line = data[:cut].count(b"\n") + 1
    with pytest.raises(ValueError, match=f"line {bad_line} of the block"):
        _rows.parse(bad + b"1 2 3 4 5 x\n", 6, threads)
