"""Streaming reader for LAMMPS / LIGGGHTS text dumps (``dump custom`` and ``dump local``).

Design
------
* The file is memory-mapped.  Frame boundaries are found with ``mmap.find`` on ``b"\\nITEM:"``;
  header items (``TIMESTEP``, ``TIME``, ``UNITS``, ``NUMBER OF ATOMS|ENTRIES``, ``BOX BOUNDS``,
  ``ATOMS|ENTRIES <names>``) are read by their names, never by position, so any column order works.
* The rows of a frame (one contiguous byte range) are parsed by a C CSV reader
  (:mod:`silowf.io.dump_rows`: silowf's native parser unless another is chosen) with every column typed ``float64``.  LIGGGHTS writes a space after each field, so a frame
  whose first row ends in a space gets one extra, ignored, column.  CRLF line ends are accepted.
  With the native parser the regular frames (canonical headers, clean rows) are read many per call,
  headers included (:mod:`silowf.io.dump_batch`), and only the others by the code here; with pandas or
  pyarrow consecutive small frames with the same columns are parsed in one call (at most
  ``batch_bytes`` of text) to amortise the per-call overhead, then split by row counts; memory stays
  bounded by ``max(one frame, batch_bytes)``.
* Only when the fast parser rejects a block is it re-read line by line in Python, to find the exact
  offending line (or to accept irregular whitespace such as several blanks between fields).
* Validation (``validate=True``): row count equals ``NUMBER OF ...``; positions finite; id columns
  integral, >= 1 (or -1 in the body columns ``NO_BODY_COLUMNS``) and < 2**53; ``id`` unique within
  an atom frame.  Failures raise
  :class:`silowf.errors.DumpFormatError` naming the file, the frame index, the timestep and the line.
* A last frame that was cut short (engine killed mid-write: header incomplete, fewer rows than
  announced, or a partial last line) is dropped with a :class:`TruncatedFrameWarning`; the reader
  records it in :attr:`DumpReader.dropped`.

Local dumps only name their columns ``c_ID[k]``; pass ``columns=[...]`` (e.g. one list of
``dumps/columns.json``) to give them names.
"""

from __future__ import annotations

import mmap
import os
import warnings
from typing import Iterator, Sequence

import numpy as np

from silowf.errors import DumpFormatError
from silowf.io.dump_batch import native_frames
from silowf.io.dump_frame import (ID_COLUMNS, POSITION_COLUMNS, DumpFrame, FrameHeader, column_names,
                                  finish_frame)
from silowf.io.dump_rows import ROW_ERRORS, check_engine, default_engine, parse_lines, parse_rows
from silowf.io.timeseries import read_timeseries

__all__ = [
    "DumpFrame",
    "DumpReader",
    "TruncatedFrameWarning",
    "iter_dump_frames",
    "read_timeseries",
    "POSITION_COLUMNS",
    "ID_COLUMNS",
]

_ITEM = b"ITEM:"
_NL_ITEM = b"\nITEM:"
_HEADER_LIMIT = 1 << 16  # an ITEM line longer than this is not a dump header


class TruncatedFrameWarning(UserWarning):
    """The last frame of a dump was incomplete and has been dropped."""


class DumpReader:
    """Iterate over the frames of one dump file (see the module docstring).

    Use as a context manager or call :meth:`close`.  ``columns`` renames the columns (required
    for meaningful names in local dumps).  ``batch_bytes`` bounds the text parsed per C call of the
    pandas and pyarrow parsers (the native one reads the regular frames in batches of
    ``dump_batch.BATCH_BYTES``, the others where they lie);
    ``engine`` is the row parser (``native``, ``pandas`` or ``pyarrow``; default ``SILOWF_DUMP_ENGINE``,
    else ``native``).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        columns: Sequence[str] | None = None,
        *,
        validate: bool = True,
        batch_bytes: int = 4 << 20,
        use_threads: bool = True,
        engine: str | None = None,
    ):
        self.path = str(path)
        self.columns = list(columns) if columns is not None else None
        self.validate = validate
        self.use_threads = use_threads
        self.engine = default_engine() if engine is None else check_engine(engine, "engine")
        # the native parser's call costs microseconds: frames are parsed where they lie, never joined
        self.batch_bytes = 0 if self.engine == "native" else int(batch_bytes)
        self.dropped: list[dict] = []  # truncated frames dropped: {"file", "frame", "step", "reason"}
        self._line_cache: tuple[int, int] = (0, 1)  # (offset, line number at offset)
        self._pamm = None
        self._mm = None
        self._fh = None
        try:
            self._fh = open(self.path, "rb")
        except OSError as exc:
            raise DumpFormatError(f"{self.path}: cannot open dump: {exc.strerror}") from exc
        size = os.fstat(self._fh.fileno()).st_size
        self.size = size
        if size == 0:
            self._mm = None
        else:
            self._mm = mmap.mmap(self._fh.fileno(), 0, access=mmap.ACCESS_READ)
        self._check_is_dump()

    # ------------------------------------------------------------------ housekeeping
    def close(self) -> None:
        if self._pamm is not None:
            self._pamm.close()
            self._pamm = None
        if self._mm is not None:
            self._mm.close()
            self._mm = None
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self) -> "DumpReader":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _check_is_dump(self) -> None:
        if self._mm is None:
            raise DumpFormatError(f"{self.path}: empty file, not a LAMMPS/LIGGGHTS dump (no frames)")
        head = self._mm[: min(self.size, 256)]
        stripped = head.lstrip(b" \t\r\n")
        if not stripped.startswith(_ITEM):
            if not stripped and self.size <= 256:
                raise DumpFormatError(f"{self.path}: file holds only blank lines, no dump frames")
            first = stripped.split(b"\n", 1)[0][:60]
            if b"\0" in head:
                desc = "binary data"
            else:
                desc = repr(first.decode("utf-8", "replace"))
            raise DumpFormatError(
                f"{self.path}: not a LAMMPS/LIGGGHTS text dump (line 1 should start with "
                f"'ITEM:', found {desc})"
            )

    # ------------------------------------------------------------------ line numbers
    def line_of(self, offset: int) -> int:
        """1-based line number of byte ``offset`` (counts newlines; cached forward)."""
        mm = self._mm
        o0, l0 = self._line_cache
        if offset < o0:
            o0, l0 = 0, 1
        n = 0
        pos = o0
        step = 64 << 20
        while pos < offset:
            end = min(offset, pos + step)
            n += mm[pos:end].count(b"\n")
            pos = end
        self._line_cache = (offset, l0 + n)
        return l0 + n

    def row_line(self, frame: DumpFrame, row: int) -> int:
        """Exact line of data row ``row`` (skips blank lines like the parser does)."""
        if self._mm is None:
            return frame.line + row
        mm = self._mm
        pos = frame.offset
        line = frame.line
        seen = -1
        end = self.size
        while pos < end:
            eol = mm.find(b"\n", pos)
            if eol < 0:
                eol = end
            if mm[pos:eol].strip():
                seen += 1
                if seen == row:
                    return line
            pos = eol + 1
            line += 1
        return line

    # ------------------------------------------------------------------ header scanning
    def _readline(self, pos: int) -> tuple[bytes | None, int]:
        """The line at ``pos`` (stripped) and the offset after it; (None, pos) at EOF."""
        mm = self._mm
        if pos >= self.size:
            return None, pos
        eol = mm.find(b"\n", pos, pos + _HEADER_LIMIT)
        if eol < 0:
            if self.size - pos < _HEADER_LIMIT:
                return None, pos  # unterminated last line: truncated header
            raise DumpFormatError(f"{self.path}, line {self.line_of(pos)}: header line too long")
        return mm[pos:eol].strip(), eol + 1

    def _scan_header(self, pos: int, index: int) -> FrameHeader | None | str:
        """Parse the header at ``pos``.  Returns a header, ``None`` at EOF, or the reason string
        when the header is cut short by the end of the file."""
        step = None
        n = None
        box = None
        time = None
        units = None
        start = pos
        while True:
            line, nxt = self._readline(pos)
            if line is None:
                if pos > start or self._mm[pos : self.size].strip():
                    return "header cut short by the end of the file"
                return None
            if not line:
                pos = nxt
                if pos >= self.size:
                    return "header cut short by the end of the file" if pos > start else None
                continue
            if not line.startswith(_ITEM):
                raise DumpFormatError(
                    f"{self.path}: frame {index}, line {self.line_of(pos)}: expected an 'ITEM:' "
                    f"header line, found {line[:60].decode('utf-8', 'replace')!r}"
                )
            item = line[5:].strip().decode("utf-8", "replace")
            upper = item.upper()
            if upper.startswith("ATOMS") or upper.startswith("ENTRIES"):
                kind = "atoms" if upper.startswith("ATOMS") else "entries"
                raw = item.split()[1:]
                if step is None or n is None:
                    raise DumpFormatError(
                        f"{self.path}: frame {index}, line {self.line_of(pos)}: "
                        f"'ITEM: {kind.upper()}' before TIMESTEP / NUMBER OF ..."
                    )
                if not raw:
                    raise DumpFormatError(
                        f"{self.path}: frame {index} (timestep {step}), line {self.line_of(pos)}: "
                        "no column names after 'ITEM: ATOMS|ENTRIES'"
                    )
                if nxt > self.size or (nxt == self.size and self._mm[nxt - 1 : nxt] != b"\n"):
                    return "header cut short by the end of the file"
                names = column_names(raw, self.columns, f"{self.path}: frame {index}")
                data_start = nxt
                data_end, guessed = self._find_end(data_start, n)
                h = FrameHeader(index, start, step, kind, n, names, box, time, data_start, data_end)
                h.guessed = guessed
                h.units = units
                return h
            # single-value items
            val, nxt2 = self._readline(nxt)
            if val is None:
                return "header cut short by the end of the file"
            where = lambda nxt=nxt: (  # noqa: E731
                f"{self.path}: frame {index}, line {self.line_of(nxt)}"
            )
            try:
                if upper == "TIMESTEP":
                    step = int(val)
                    nxt = nxt2
                elif upper.startswith("NUMBER OF"):
                    n = int(val)
                    if n < 0:
                        raise ValueError
                    nxt = nxt2
                elif upper == "TIME":
                    time = float(val)
                    nxt = nxt2
                elif upper == "UNITS":
                    units = val.decode("utf-8", "replace").strip().lower()
                    nxt = nxt2
                elif upper.startswith("BOX BOUNDS"):
                    rows = []
                    p = nxt
                    for _ in range(3):
                        v, p2 = self._readline(p)
                        if v is None:
                            return "header cut short by the end of the file"
                        rows.append([float(x) for x in v.split()])
                        p = p2
                    if len({len(r) for r in rows}) != 1 or len(rows[0]) not in (2, 3):
                        raise ValueError
                    box = np.array(rows)
                    nxt = p
                else:
                    # unknown item: skip its lines up to the next ITEM
                    q = self._mm.find(_NL_ITEM, nxt - 1)
                    if q < 0:
                        return "header cut short by the end of the file"
                    nxt = q + 1
            except ValueError:
                if nxt2 >= self.size:
                    return "header cut short by the end of the file"
                raise DumpFormatError(
                    f"{where()}: bad value {val[:60].decode('utf-8', 'replace')!r} for "
                    f"'ITEM: {item}'"
                ) from None
            pos = nxt

    _GUESS_MIN_ROWS = 20_000

    def _find_end(self, data_start: int, n: int) -> tuple[int, bool]:
        """End of the rows starting at ``data_start`` (offset of the next ``ITEM:`` line, or EOF).

        For large frames the search for the next header starts at 90 % of the size expected
        from the first rows' length; the result is then *guessed* and verified by the parser
        (any header line inside the range makes the parse fail; see :meth:`_parse_guessed`)."""
        mm = self._mm
        if n >= self._GUESS_MIN_ROWS:
            p = data_start
            for _ in range(64):
                p = mm.find(b"\n", p) + 1
                if p <= 0:
                    break
            if p > data_start:
                g = data_start + int(0.9 * n * (p - data_start) / 64.0)
                if g < self.size:
                    q = mm.find(_NL_ITEM, g)
                    if q >= 0:
                        return q + 1, True
        q = mm.find(_NL_ITEM, data_start - 1)
        return (self._tail_end(data_start) if q < 0 else q + 1), False

    def _tail_end(self, data_start: int) -> int:
        """EOF, or the start of a last line that is a cut-short ``ITEM:`` header (file cut mid-header)."""
        nl = self._mm.rfind(b"\n", data_start - 1, self.size)
        tail = bytes(self._mm[nl + 1:self.size]) if nl >= 0 else b""
        if tail and b"ITEM: TIMESTEP".startswith(tail):
            return nl + 1
        return self.size

    def _parse_guessed(self, h: FrameHeader) -> np.ndarray | None:
        """Parse a frame whose end was guessed; None (and ``h.data_end`` made exact) if the guess
        was wrong or the frame is not clean (the normal path then handles it)."""
        try:
            trailing = self._detect_trailing(h.data_start, h.data_end)
            arr = self._parse_fast(h.data_start, h.data_end, len(h.names), trailing)
            if arr.shape[0] == h.n:
                h.trailing = trailing
                return arr
        except ROW_ERRORS:
            pass
        q = self._mm.find(_NL_ITEM, h.data_start - 1)
        h.data_end = self._tail_end(h.data_start) if q < 0 else q + 1
        h.guessed = False
        return None

    # ------------------------------------------------------------------ parsing
    def _parse_fast(self, start: int, end: int, ncol: int, trailing: bool) -> np.ndarray:
        if self.engine == "pyarrow":
            # zero-copy slice of pyarrow's own mapping of the file (no buffer exported from self._mm)
            import pyarrow as pa

            if self._pamm is None:
                self._pamm = pa.memory_map(self.path, "r")
            data = self._pamm.read_at(end - start, start)
        else:
            data = self._mm[start:end]
        return self._parse_bytes(data, ncol, trailing)

    def _parse_bytes(self, data, ncol: int, trailing: bool) -> np.ndarray:
        return parse_rows(data, ncol, trailing, engine=self.engine, use_threads=self.use_threads)

    def _parse_slow(self, h: FrameHeader, start: int, end: int, allow_partial_tail: bool):
        """Line-by-line parse of one frame's rows; raises with the exact line on error.

        Returns (array, truncated_reason|None)."""
        return parse_lines(self._mm, start, end, len(h.names), self.line_of(start),
                           f"{self.path}: frame {h.index} (timestep {h.step})", allow_partial_tail)

    def _frame(self, h: FrameHeader, arr: np.ndarray) -> DumpFrame:
        data = {name: arr[:, k] for k, name in enumerate(h.names)}
        fr = DumpFrame(
            self.path, h.index, h.step, h.kind, h.n, list(h.names), data, box=h.box,
            time=h.time, offset=h.data_start, reader=self, units=h.units,
        )
        return finish_frame(fr, self.validate)

    def _block_tail(self, h: FrameHeader, is_last: bool) -> tuple[int, int]:
        """Byte range of the rows of ``h``; for the last frame drop trailing blank lines."""
        start, end = h.data_start, h.data_end
        if is_last:
            mm = self._mm
            e = end
            while e > start and mm[e - 1 : e] in (b" ", b"\t", b"\r", b"\n", b"\0"):
                e -= 1
            if e == start:
                return start, start
            nl = mm.find(b"\n", e, end)
            end = nl + 1 if nl >= 0 else end
        return start, end

    def _detect_trailing(self, start: int, end: int) -> bool:
        mm = self._mm
        eol = mm.find(b"\n", start, end)
        if eol < 0:
            eol = end
        line = mm[start:eol].rstrip(b"\r")
        return line.endswith(b" ")

    def _drop(self, h: FrameHeader | None, index: int, step, reason: str) -> None:
        info = {"file": self.path, "frame": index, "step": step, "reason": reason}
        self.dropped.append(info)
        warnings.warn(
            f"{self.path}: dropping truncated last frame {index}"
            + (f" (timestep {step})" if step is not None else "")
            + f": {reason}",
            TruncatedFrameWarning,
            stacklevel=3,
        )

    def frames(self) -> Iterator[DumpFrame]:
        """Yield frames in file order (see module docstring for the checks)."""
        pos = 0
        index = 0
        pending: list[FrameHeader] = []
        pending_bytes = 0
        while True:
            if self.engine == "native":  # the regular frames many at a time; this loop reads the others
                yield from self._flush(pending)
                pending, pending_bytes = [], 0
                pos, index = yield from native_frames(self, pos, index)
                if pos >= self.size:
                    return
            h = self._scan_header(pos, index)
            if h is None:
                break
            if isinstance(h, str):
                yield from self._flush(pending)
                pending = []
                self._drop(None, index, None, h)
                return
            if h.guessed:
                arr = self._parse_guessed(h)
                if arr is not None:
                    yield from self._flush(pending)
                    pending, pending_bytes = [], 0
                    yield self._checked(h, arr)
                    pos = h.data_end
                    index += 1
                    continue
            is_last = h.data_end >= self.size
            start, end = self._block_tail(h, is_last)
            h.data_end = end if is_last else h.data_end
            h.trailing = self._detect_trailing(start, end) if end > start else False
            size = h.data_end - h.data_start
            if is_last:
                yield from self._flush(pending)
                pending = []
                fr = self._read_last(h)
                if fr is not None:
                    yield fr
                return
            if pending and (
                pending[0].names != h.names
                or pending[0].trailing != h.trailing
                or pending_bytes + size > self.batch_bytes
            ):
                yield from self._flush(pending)
                pending, pending_bytes = [], 0
            if size == 0:
                yield from self._flush(pending)
                pending, pending_bytes = [], 0
                yield self._checked(h, np.empty((0, len(h.names))))
            else:
                pending.append(h)
                pending_bytes += size
            pos = h.data_end
            index += 1
        yield from self._flush(pending)

    __iter__ = frames

    def _flush(self, pending: list[FrameHeader]) -> Iterator[DumpFrame]:
        if not pending:
            return
        # frames of a batch are parsed together only when they are contiguous in memory
        # concatenation: join the row ranges of each frame into one buffer
        ncol = len(pending[0].names)
        trailing = pending[0].trailing
        if len(pending) == 1:
            h = pending[0]
            yield self._checked(h, self._parse_range(h, h.data_start, h.data_end, ncol, trailing))
            return
        parts = [self._mm[h.data_start : h.data_end] for h in pending]
        arr = None
        # cheap pre-check: one newline per announced row in every frame of the batch
        if all(p.count(b"\n") == h.n for p, h in zip(parts, pending)):
            joined = b"".join(parts)
            try:
                arr = self._parse_bytes(joined, ncol, trailing)
            except ROW_ERRORS:
                arr = None
            del joined
        del parts
        if arr is not None and arr.shape[0] == sum(h.n for h in pending):
            r = 0
            for h in pending:
                yield self._checked(h, arr[r : r + h.n])
                r += h.n
            return
        # something is wrong somewhere in the batch: go frame by frame to name it
        for h in pending:
            yield self._checked(h, self._parse_range(h, h.data_start, h.data_end, ncol, trailing))

    def _parse_range(self, h: FrameHeader, start: int, end: int, ncol: int, trailing: bool):
        if end <= start:
            return np.empty((0, ncol))
        try:
            return self._parse_fast(start, end, ncol, trailing)
        except ROW_ERRORS:
            arr, _ = self._parse_slow(h, start, end, allow_partial_tail=False)
            return arr

    def _checked(self, h: FrameHeader, arr: np.ndarray) -> DumpFrame:
        if arr.shape[0] != h.n:
            raise DumpFormatError(
                f"{self.path}: frame {h.index} (timestep {h.step}), line "
                f"{self.line_of(h.data_start)}: NUMBER OF {'ATOMS' if h.kind == 'atoms' else 'ENTRIES'}"
                f" is {h.n} but the frame has {arr.shape[0]} rows"
            )
        return self._frame(h, arr)

    def _read_last(self, h: FrameHeader) -> DumpFrame | None:
        ncol = len(h.names)
        start, end = h.data_start, h.data_end
        reason = None
        arr = None
        if end > start:
            # a last row without newline is complete only if it looks like the others
            tail_nl = self._mm[end - 1 : end] == b"\n"
            if not tail_nl and h.trailing:
                last_line_start = self._mm.rfind(b"\n", start, end) + 1
                if not self._mm[last_line_start:end].rstrip(b"\r").endswith(b" "):
                    reason = "last line cut short (no trailing separator/newline)"
            if reason is None:
                try:
                    arr = self._parse_fast(start, end, ncol, h.trailing)
                except ROW_ERRORS:
                    arr, reason = self._parse_slow(h, start, end, allow_partial_tail=True)
        else:
            arr = np.empty((0, ncol))
        if reason is None and arr.shape[0] < h.n:
            reason = f"{arr.shape[0]} of {h.n} rows present"
        if reason is not None:
            self._drop(h, h.index, h.step, reason)
            return None
        return self._checked(h, arr)


def iter_dump_frames(
    path: str | os.PathLike,
    columns: Sequence[str] | None = None,
    *,
    validate: bool = True,
    dropped: list | None = None,
    batch_bytes: int = 4 << 20,
) -> Iterator[DumpFrame]:
    """Yield the frames of a LAMMPS/LIGGGHTS text dump, one at a time.

    ``columns`` renames the columns (needed for ``dump local``, whose header only says
    ``c_ID[k]``).  Truncated last frames are dropped with a :class:`TruncatedFrameWarning`; pass a
    list as ``dropped`` to receive their descriptions.  Corrupt frames raise
    :class:`~silowf.errors.DumpFormatError`.
    """
    with DumpReader(path, columns, validate=validate, batch_bytes=batch_bytes) as rd:
        try:
            yield from rd.frames()
        finally:
            if dropped is not None:
                dropped.extend(rd.dropped)
