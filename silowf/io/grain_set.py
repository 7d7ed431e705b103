"""The grains of a trajectory: which ids, and their per-grain constants (``docs/formats.md``, ``/grains``).

The grain set is the union of the ids over all frames of the grain dump.  Where the first frame holds them
all (silowf's own dumps: the settled packing), the converter takes it from that frame in its one pass; a
dump whose grains appear over time (LIGGGHTS ``fix insert/*``: a first frame with 0 atoms, insertion in
waves) makes it stop at the first frame with a new id (:class:`GrainsAppear`) and start again from
:func:`first_rows`: each grain's row of the first frame in which it appears, whence its constants (radius,
mass, shape).  :func:`check_constants` refuses a grain whose constant changes from one frame to another
(an id that LIGGGHTS gave to a new grain after the old one left, with another size).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from silowf.io.columns import POS, pick
from silowf.io.dump_frame import DumpFrame
from silowf.io.sources import FrameSource

__all__ = ["CONSTANT_COLUMNS", "FirstRows", "GrainsAppear", "StaticAtoms", "check_constants", "first_rows",
           "known_rows"]

#: per-grain columns that must not change between frames (SI after :func:`silowf.io.foreign.to_si`)
CONSTANT_COLUMNS = ("radius", "mass", "shapex", "shapey", "shapez", "blockiness1", "blockiness2")


class GrainsAppear(Exception):
    """A grain frame holds an id that is not in the grain set taken from the first frame (or the first
    frame is empty): the conversion starts again with :func:`first_rows`."""


@dataclass(frozen=True)
class FirstRows:
    """``frame``: one row per grain, its row of the first frame in which it appears (columns of the dump's
    frames; path, index and timestep of the first frame with rows); ``first_frame[k]``: the index of that
    frame for row ``k``."""

    frame: DumpFrame
    first_frame: np.ndarray


def known_rows(sorted_ids: np.ndarray, ids) -> tuple[np.ndarray, np.ndarray]:
    """(rows of ``ids`` in ``sorted_ids``, which of them are there at all)."""
    ids = np.asarray(ids, np.int64)
    idx = np.searchsorted(sorted_ids, ids)
    if not sorted_ids.size:
        return idx, np.zeros(ids.size, bool)
    return idx, (idx < sorted_ids.size) & (sorted_ids[np.minimum(idx, sorted_ids.size - 1)] == ids)


def first_rows(paths: Sequence[Path], names: list[str] | None, convert_units: bool) -> FirstRows | None:
    """Each grain's row of the first frame of ``paths`` in which its id appears (None: no frame has a row).
    One pass over the frames; memory: the rows kept (one per grain) and one frame."""
    src = FrameSource(paths, names, convert_units=convert_units)
    known = np.empty(0, np.int64)
    parts: list[dict] = []
    where: list[np.ndarray] = []
    first = None
    try:
        for fr in src.frames():
            if not fr.n:
                continue
            if first is None:
                first = fr
            elif fr.names != first.names:
                raise fr.error(f"columns {' '.join(fr.names)} differ from those of frame {first.index} "
                               f"({' '.join(first.names)})")
            ids = np.asarray(fr["id"], np.int64)
            _, seen = known_rows(known, ids)
            new = np.flatnonzero(~seen)
            if new.size:
                uniq, at = np.unique(ids[new], return_index=True)  # a duplicated id: refused by the writer
                rows = new[at]
                parts.append({k: np.asarray(fr.data[k])[rows] for k in first.names})
                where.append(np.full(rows.size, fr.index, np.int64))
                known = np.union1d(known, uniq)
    finally:
        src.close()
    if first is None:
        return None
    data = {k: np.concatenate([p[k] for p in parts]) for k in first.names}
    frame = DumpFrame(first.path, first.index, first.step, first.kind, int(data["id"].size), list(first.names),
                      data, box=first.box, time=first.time, units=first.units)
    return FirstRows(frame, np.concatenate(where))


def check_constants(frame: DumpFrame, rows: np.ndarray, idx: np.ndarray, constants: dict[str, np.ndarray],
                    first_frame: np.ndarray) -> None:
    """Refuse (:class:`DumpFormatError`) a grain whose ``CONSTANT_COLUMNS`` value in ``frame`` (its rows
    ``rows``, grains ``idx``) differs from ``constants`` (per grain, from the frame ``first_frame``)."""
    for name, ref in constants.items():
        if name not in frame.data:
            continue
        v = np.asarray(frame.data[name], np.float64)
        v = v if rows.size == v.size else v[rows]
        r = ref[idx]
        bad = v != r
        if bad.any() and (bad := bad & ~(np.isnan(v) & np.isnan(r))).any():
            k = int(np.argmax(bad))
            gid = int(frame["id"][rows[k]])
            raise frame.error(
                f"grain id {gid}: {name} = {float(v[k])!r} here but {float(r[k])!r} in frame "
                f"{int(first_frame[idx[k]])}, where it first appears (a per-grain constant must not change: "
                "an id given to another grain after the first one left?)", row=int(rows[k]))


class StaticAtoms:
    """What the converter keeps of the first atom frame (rods): radii and positions in sorted-id order."""

    def __init__(self, frame: DumpFrame, order: np.ndarray):
        self.radius = (np.asarray(frame["radius"], dtype=np.float64)[order]
                       if "radius" in frame.data else None)
        names = pick(frame, POS)
        self.position = frame.columns(names)[order] if names is not None else None

    def body_lengths(self, body: np.ndarray, n: int) -> np.ndarray | None:
        """Tip-to-tip length [m] of each of the ``n`` bodies: twice the largest distance of its
        spheres' centres from their mean, plus a sphere diameter (exact for a straight rod of spheres)."""
        if self.radius is None or self.position is None:
            return None
        ok = body >= 0
        b, p, r = body[ok], self.position[ok], self.radius[ok]
        cnt = np.bincount(b, minlength=n).astype(float)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.stack([np.bincount(b, p[:, k], minlength=n) for k in range(3)], axis=1) / cnt[:, None]
        dist = np.linalg.norm(p - mean[b], axis=1) + r
        out = np.full(n, np.nan)
        np.fmax.at(out, b, 2.0 * dist)
        return out

