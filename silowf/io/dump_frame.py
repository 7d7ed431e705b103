"""One frame of a text dump (:class:`DumpFrame`) and the header that locates it (:class:`FrameHeader`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from silowf.errors import DumpFormatError

__all__ = ["DumpFrame", "FrameHeader", "validate_frame", "POSITION_COLUMNS", "ID_COLUMNS", "NO_BODY_COLUMNS"]

#: columns that must be finite (a NaN/Inf there means a blown-up or corrupt frame)
POSITION_COLUMNS = frozenset(
    "x y z xu yu zu xs ys zs x_i y_i z_i x_j y_j z_j cx cy cz".split()
)
#: body id columns that may be -1: LIGGGHTS writes -1 as the multisphere body (``mol`` of an atom,
#: ``body_i``/``body_j`` of a contact) of a sphere whose body is being removed in that step
NO_BODY_COLUMNS = frozenset({"mol", "body_i", "body_j"})
#: integer identifier columns (must be integral, >= 1; -1 also in NO_BODY_COLUMNS)
ID_COLUMNS = frozenset("id mol id_i id_j body_i body_j".split())
_MAX_ID = 2.0**53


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


def validate_frame(fr: DumpFrame) -> set:
    """Check the frame; returns the id columns verified integral (converted by the caller)."""
    ok_ids = set()
    for name in fr.names:
        col = fr.data[name]
        if name in POSITION_COLUMNS:
            if not np.isfinite(col).all():
                r = int(np.argmax(~np.isfinite(col)))
                raise fr.error(f"non-finite position {name} = {_fmt(col[r])}", row=r)
        elif name in ID_COLUMNS:
            # NaN fails every comparison, so it is caught by the first test. Body ids may be -1
            # (NO_BODY_COLUMNS): LIGGGHTS' body of a sphere whose body is being deleted.
            lo = (col >= 1) | ((col == -1) & (name in NO_BODY_COLUMNS))
            if not (lo.all() and (col < _MAX_ID).all() and (col == np.rint(col)).all()):
                bad = ~(lo & (col < _MAX_ID) & (col == np.rint(col)))
                r = int(np.argmax(bad))
                raise fr.error(f"id out of range: {name} = {_fmt(col[r])}", row=r)
            ok_ids.add(name)
    if fr.kind == "atoms" and "id" in fr.data and fr.n > 1:
        ids = fr.data["id"].astype(np.int64)
        top = int(ids.max())
        if top <= 8 * fr.n + 1024:
            dup_ids = np.flatnonzero(np.bincount(ids, minlength=top + 1) > 1)
            if dup_ids.size:
                r = int(np.flatnonzero(ids == dup_ids[0])[1])
                raise fr.error(f"duplicate atom id {int(ids[r])}", row=r)
        else:
            order = np.argsort(ids, kind="stable")
            dup = np.flatnonzero(ids[order][1:] == ids[order][:-1])
            if dup.size:
                r = int(order[dup[0] + 1])
                raise fr.error(f"duplicate atom id {int(ids[r])}", row=r)
    return ok_ids


def _fmt(v) -> str:
    v = float(v)
    return str(int(v)) if v.is_integer() else repr(v)
