"""One frame of a text dump (:class:`DumpFrame`) and the header that locates it (:class:`FrameHeader`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from silowf.errors import DumpFormatError

__all__ = ["DumpFrame", "FrameHeader", "validate_frame", "finish_frame", "batch_columns", "column_names",
           "POSITION_COLUMNS", "ID_COLUMNS", "NO_BODY_COLUMNS", "INT_COLUMNS"]

#: columns that must be finite (a NaN/Inf there means a blown-up or corrupt frame)
POSITION_COLUMNS = frozenset(
    "x y z xu yu zu xs ys zs x_i y_i z_i x_j y_j z_j cx cy cz".split()
)
#: body id columns that may be -1: LIGGGHTS writes -1 as the multisphere body (``mol`` of an atom,
#: ``body_i``/``body_j`` of a contact) of a sphere whose body is being removed in that step
NO_BODY_COLUMNS = frozenset({"mol", "body_i", "body_j"})
#: integer identifier columns (must be integral, >= 1; -1 also in NO_BODY_COLUMNS)
ID_COLUMNS = frozenset("id mol id_i id_j body_i body_j".split())
#: other columns converted to int64 when integral
INT_COLUMNS = frozenset("type mesh triangle periodic".split())
_MAX_ID = 2.0**53


def column_names(raw: list[str], columns: Sequence[str] | None, where: str) -> list[str]:
    """The names of a frame's columns: ``raw`` (its ``ITEM: ATOMS|ENTRIES`` names) or ``columns`` instead."""
    if columns is None:
        return raw
    columns = list(columns)
    if len(columns) != len(raw):
        raise DumpFormatError(
            f"{where}: the dump has {len(raw)} columns ({' '.join(raw[:6])} ...) but the column "
            f"list has {len(columns)} ({' '.join(columns[:6])} ...)"
        )
    return columns


class DumpFrame:
    """One frame of a dump.

    ``data`` maps column name -> 1-D ``float64`` array (integral id-like columns are converted to
    ``int64``); ``index`` is the 0-based frame index in the file; ``line`` (computed on demand
    while the reader is open) is the 1-based line number of the first data row; ``box`` is the
    ``BOX BOUNDS`` block as an array of shape (3, 2) or (3, 3); ``time`` is ``ITEM: TIME`` if any;
    ``units`` is ``ITEM: UNITS`` (e.g. ``"si"``) if any, else None.
    """

    __slots__ = ("path", "index", "step", "kind", "n", "names", "data", "box", "time", "offset",
                 "units", "_line", "_reader")

    def __init__(self, path, index, step, kind, n, names, data, box=None, time=None, offset=0,
                 line=None, reader=None, units=None):
        self.path = path
        self.index = index
        self.step = step
        self.kind = kind  # "atoms" (dump custom) or "entries" (dump local)
        self.n = n
        self.names = names
        self.data = data
        self.box = box
        self.time = time
        self.offset = offset  # byte offset of the first data row
        self.units = units
        self._line = line
        self._reader = reader

    def __repr__(self) -> str:
        return (f"DumpFrame(path={self.path!r}, index={self.index}, step={self.step}, "
                f"kind={self.kind!r}, n={self.n}, names={self.names!r})")

    @property
    def line(self) -> int:
        if self._line is None:
            if self._reader is not None and self._reader._mm is not None:
                self._line = self._reader.line_of(self.offset)
            else:
                return 0
        return self._line

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]

    def __contains__(self, name: str) -> bool:
        return name in self.data

    def columns(self, names: Sequence[str]) -> np.ndarray:
        """Stack the named columns into an (n, len(names)) float64 array."""
        if self.n == 0:
            return np.empty((0, len(names)))
        return np.column_stack([np.asarray(self.data[k], dtype=np.float64) for k in names])

    def row_line(self, row: int) -> int:
        """1-based line number in the file of data row ``row`` of this frame."""
        if self._reader is not None and self._reader._mm is not None:
            return self._reader.row_line(self, row)
        return self.line + row

    def error(self, message: str, row: int | None = None) -> DumpFormatError:
        """A :class:`DumpFormatError` naming this frame (and the line of ``row``)."""
        line = self.line if row is None else self.row_line(row)
        return DumpFormatError(
            f"{self.path}: frame {self.index} (timestep {self.step}), line {line}: {message}"
        )


@dataclass
class FrameHeader:
    """Where one frame's header items and rows are in the file (byte offsets)."""

    index: int
    start: int  # offset of the first ITEM line
    step: int
    kind: str
    n: int
    names: list[str]
    box: np.ndarray | None
    time: float | None
    data_start: int
    data_end: int  # exclusive; includes the final newline
    trailing: bool = False
    guessed: bool = False  # data_end found by a search that skipped ahead (verified by parsing)
    units: str | None = None  # ITEM: UNITS


def _bad_position(col: np.ndarray) -> np.ndarray | None:
    """Mask of the non-finite values of a position column, or None when all are finite."""
    return None if np.isfinite(col).all() else ~np.isfinite(col)


def _bad_id(name: str, col: np.ndarray) -> np.ndarray | None:
    """Mask of the values of an id column that are not integral ids in [1, 2**53) (or -1 where the column
    may hold it, NO_BODY_COLUMNS), or None when all are good.  NaN fails every comparison."""
    lo = (col >= 1) | ((col == -1) & (name in NO_BODY_COLUMNS))
    if lo.all() and (col < _MAX_ID).all() and (col == np.rint(col)).all():
        return None
    return ~(lo & (col < _MAX_ID) & (col == np.rint(col)))


def _first_duplicate(ids: np.ndarray) -> int | None:
    """Row of the second occurrence of the first duplicated id (int64 ids >= 1), or None."""
    top = int(ids.max())
    if top <= 8 * ids.size + 1024:
        dup_ids = np.flatnonzero(np.bincount(ids, minlength=top + 1) > 1)
        return int(np.flatnonzero(ids == dup_ids[0])[1]) if dup_ids.size else None
    order = np.argsort(ids, kind="stable")
    dup = np.flatnonzero(ids[order][1:] == ids[order][:-1])
    return int(order[dup[0] + 1]) if dup.size else None


def validate_frame(fr: DumpFrame) -> set:
    """Check the frame; returns the id columns verified integral (converted by the caller)."""
    ok_ids = set()
    for name in fr.names:
        col = fr.data[name]
        if name in POSITION_COLUMNS:
            bad = _bad_position(col)
            if bad is not None:
                r = int(np.argmax(bad))
                raise fr.error(f"non-finite position {name} = {_fmt(col[r])}", row=r)
        elif name in ID_COLUMNS:
            bad = _bad_id(name, col)
            if bad is not None:
                r = int(np.argmax(bad))
                raise fr.error(f"id out of range: {name} = {_fmt(col[r])}", row=r)
            ok_ids.add(name)
    if fr.kind == "atoms" and "id" in fr.data and fr.n > 1:
        ids = fr.data["id"].astype(np.int64)
        r = _first_duplicate(ids)
        if r is not None:
            raise fr.error(f"duplicate atom id {int(ids[r])}", row=r)
    return ok_ids


def _integral(col: np.ndarray) -> bool:
    return bool(np.all(col == np.rint(col)))  # NaN compares unequal: not integral


def finish_frame(fr: DumpFrame, validate: bool) -> DumpFrame:
    """Validate ``fr`` (``validate``) and convert its integral id-like columns to int64, in place."""
    data = fr.data
    integral = validate_frame(fr) if validate else set()
    for name in fr.names:
        if name in integral:
            data[name] = data[name].astype(np.int64)
        elif (name in INT_COLUMNS and name not in ID_COLUMNS) or (not validate and name in ID_COLUMNS):
            if _integral(data[name]):
                data[name] = data[name].astype(np.int64)
    return fr


def batch_columns(kind: str, names: Sequence[str], cols: np.ndarray, counts: Sequence[int],
                  validate: bool) -> dict[str, np.ndarray] | None:
    """Check and convert consecutive frames with the same ``names`` at once (``cols[k]``: column k of all
    their rows, frame after frame, ``counts`` rows each) as :func:`finish_frame` does each frame: returns the
    columns converted to int64 (the others stay ``cols[k]``), or None when any frame fails a check or a
    column is integral in some frames only (then each frame must be finished on its own, which names the
    error)."""
    out: dict[str, np.ndarray] = {}
    for k, name in enumerate(names):
        col = cols[k]
        if validate and name in POSITION_COLUMNS:
            if _bad_position(col) is not None:
                return None
        elif validate and name in ID_COLUMNS:
            if _bad_id(name, col) is not None:
                return None
            out[name] = col.astype(np.int64)
        elif name in INT_COLUMNS or name in ID_COLUMNS:
            if _integral(col):
                out[name] = col.astype(np.int64)
            elif any(_integral(part) for part in np.split(col, np.cumsum(counts)[:-1])):
                return None
    if validate and kind == "atoms" and "id" in out and _batch_has_duplicate(out["id"], counts):
        return None
    return out


def _batch_has_duplicate(ids: np.ndarray, counts: Sequence[int]) -> bool:
    """Whether an id repeats within one of the frames (``counts`` rows each) of ``ids`` (int64, >= 1)."""
    if ids.size < 2:
        return False
    if len(counts) == 1:
        return _first_duplicate(ids) is not None
    span = int(ids.max()) + 1
    if span * len(counts) >= 2**62:
        return True  # keys would overflow: let each frame be checked on its own
    key = np.repeat(np.arange(len(counts), dtype=np.int64) * span, counts) + ids
    if span * len(counts) <= 8 * ids.size + 1024:
        return bool((np.bincount(key) > 1).any())
    key.sort()
    return bool((key[1:] == key[:-1]).any())


def _fmt(v) -> str:
    v = float(v)
    return str(int(v)) if v.is_integer() else repr(v)
