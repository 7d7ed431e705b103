"""The numeric rows of a dump frame: bytes -> (rows, columns) float64 array.

Three parsers are available (``ENGINES``): silowf's own C++ parser (``"native"``, the default:
``silowf/io/native/``, an exact fast path for the short decimals engines write and ``std::from_chars``
for the rest, a block cut at newlines into parts parsed in parallel above 1 MB; the reader gives it
the regular frames of a file many at a time, :mod:`silowf.io.dump_batch`), ``pyarrow.csv`` (``"pyarrow"``, with the ``arrow`` extra) and pandas' C
reader (``"pandas"``).  ``SILOWF_DUMP_ENGINE`` or ``engine=`` picks one; ``benchmarks/parse_speed.py``
measures all three side by side (real dumps have many frames of a few hundred rows, where a call's fixed
cost decides: ~1.5 ms for pyarrow, 3–6 ms for pandas on a 750-row frame, 2026-12-20).
All type every column ``float64``, ignore blank lines and, for LIGGGHTS' trailing blank after each
field, one extra empty column.  A block they reject is re-read line by line (:func:`parse_lines`),
which names the exact offending line or accepts irregular whitespace.
"""

from __future__ import annotations

import io
import os

import numpy as np

from silowf.errors import DumpFormatError

__all__ = ["ENGINES", "CPUS", "ROW_ERRORS", "default_engine", "parse_rows", "parse_lines", "check_engine"]

ENGINES = ("native", "pandas", "pyarrow")
#: what the fast parsers raise on a block they cannot read (then :func:`parse_lines` names the line)
ROW_ERRORS: tuple[type[BaseException], ...] = (ValueError, IndexError)
try:  # the optional engine's own error type
    import pyarrow as _pa

    ROW_ERRORS = ROW_ERRORS + (_pa.ArrowInvalid,)
except ImportError:  # pragma: no cover - the extra is not installed
    _pa = None


def default_engine() -> str:
    """``SILOWF_DUMP_ENGINE`` if set (one of :data:`ENGINES`), else ``native``."""
    name = os.environ.get("SILOWF_DUMP_ENGINE", "").strip().lower()
    if not name:
        return "native"
    return check_engine(name, "SILOWF_DUMP_ENGINE")


def check_engine(name: str, where: str) -> str:
    if name not in ENGINES:
        raise DumpFormatError(f"{where} = {name!r}: expected one of {', '.join(ENGINES)}")
    if name == "pyarrow" and _pa is None:
        raise DumpFormatError(f"{where} = pyarrow: pyarrow is not installed (pip install 'silowf[arrow]')")
    return name


def parse_rows(data, ncol: int, trailing: bool, *, engine: str = "native",
               use_threads: bool = True) -> np.ndarray:
    """Rows of ``data`` (bytes or a buffer) as an (n, ncol) float64 array whose columns are
    contiguous; raises one of ``ROW_ERRORS`` when the text is not ``ncol`` numbers per line."""
    if engine == "native":
        return _parse_native(data, ncol, use_threads)
    if engine == "pyarrow":
        return _parse_pyarrow(data, ncol, trailing, use_threads)
    return _parse_pandas(data, ncol, trailing)


#: block size per parallel part of the native parser (smaller blocks are parsed by one thread)
_NATIVE_PART_BYTES = 1 << 20
#: threads of the native parser's parallel parts
CPUS = min(os.cpu_count() or 1, 8)


def _parse_native(data, ncol: int, use_threads: bool) -> np.ndarray:
    from silowf.io import _rows

    data = data if isinstance(data, bytes) else bytes(data)
    parts = min(CPUS, max(1, len(data) // _NATIVE_PART_BYTES)) if use_threads else 1
    return _rows.parse(data, ncol, parts).T


#: the NaN spellings of the engines' ``%g`` output (an empty field is an error, never NaN)
_NAN_TEXT = ["nan", "-nan", "NaN", "NAN", "-NaN"]


def _parse_pandas(data, ncol: int, trailing: bool) -> np.ndarray:
    import pandas as pd

    width = ncol + (1 if trailing else 0)
    na = {k: _NAN_TEXT for k in range(ncol)}
    if trailing:
        na[ncol] = [""]  # the field after LIGGGHTS' trailing blank
    try:
        df = pd.read_csv(
            io.BytesIO(data), sep=" ", header=None, names=range(width), index_col=False,
            dtype=np.float64, engine="c", skip_blank_lines=True, quoting=3, low_memory=False,
            keep_default_na=False, na_values=na,
        )
    except pd.errors.ParserError as exc:
        raise ValueError(str(exc)) from None
    if trailing and df[ncol].notna().any():
        raise ValueError("a value after the last column")
    out = np.empty((ncol, len(df)))  # column-major: each column contiguous
    for k in range(ncol):
        out[k] = df[k].to_numpy()
    return out.T


def _parse_pyarrow(data, ncol: int, trailing: bool, use_threads: bool) -> np.ndarray:
    import pyarrow.csv as pacsv

    names = [f"c{k}" for k in range(ncol)]
    col_names = names + (["_trail"] if trailing else [])
    table = pacsv.read_csv(
        _pa.BufferReader(data if isinstance(data, _pa.Buffer) else _pa.py_buffer(data)),
        read_options=pacsv.ReadOptions(
            column_names=col_names, use_threads=use_threads and len(data) > (1 << 20),
            block_size=1 << 20,
        ),
        parse_options=pacsv.ParseOptions(
            delimiter=" ", quote_char=False, double_quote=False, ignore_empty_lines=True
        ),
        convert_options=pacsv.ConvertOptions(
            column_types={k: _pa.float64() for k in names}, include_columns=names,
            null_values=[], strings_can_be_null=False, quoted_strings_can_be_null=False,
        ),
    )
    out = np.empty((ncol, table.num_rows))  # column-major: each column contiguous
    for k, name in enumerate(names):
        col = table.column(name)
        if col.num_chunks == 1:
            out[k] = col.chunk(0).to_numpy(zero_copy_only=False)
        else:
            out[k] = col.to_numpy()
    del table
    return out.T


def parse_lines(mm, start: int, end: int, ncol: int, line: int, where: str,
                allow_partial_tail: bool) -> tuple[np.ndarray, str | None]:
    """Line-by-line parse of ``mm[start:end]`` (first line number ``line``); raises
    :class:`DumpFormatError` ``"<where>, line L: ..."`` on a bad line.  A bad *last* line is
    accepted as a cut-short tail when ``allow_partial_tail``: returns (rows before it, reason)."""
    rows = []
    pos = start
    while pos < end:
        eol = mm.find(b"\n", pos, end)
        last = eol < 0
        if last:
            eol = end
        parts = mm[pos:eol].split()
        if parts:
            bad = None
            if len(parts) != ncol:
                bad = f"expected {ncol} values, found {len(parts)}"
            else:
                try:
                    rows.append([float(p) for p in parts])
                except ValueError:
                    tok = next(p for p in parts if not _is_float(p))
                    bad = f"non-numeric value {tok[:30].decode('utf-8', 'replace')!r}"
            if bad is not None:
                rest = mm[eol:end].strip() if not last else b""
                if allow_partial_tail and not rest:
                    return np.array(rows).reshape(-1, ncol), f"partial last line {line} ({bad})"
                raise DumpFormatError(f"{where}, line {line}: {bad}")
        pos = eol + 1
        line += 1
    arr = np.array(rows, dtype=np.float64).reshape(-1, ncol)
    return np.ascontiguousarray(arr.T).T, None


def _is_float(tok: bytes) -> bool:
    try:
        float(tok)
        return True
    except ValueError:
        return False
