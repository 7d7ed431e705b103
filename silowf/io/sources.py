"""The frames of one role (grains, bodies, contacts) read from one or several dump files.

Several files of a role are either consecutive pieces of one run (``dump … dump.*.txt``: one file
per output step, or restarts) or one file per MPI rank (``dump … dump.%.txt``): files are ordered by
their first timestep; files that start at the same timestep are ranks of the same frames, whose
rows are joined (their frames must then share every timestep).  Each frame is brought to SI and
plain coordinates (:func:`silowf.io.foreign.to_si`, :func:`silowf.io.foreign.unscale`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator, Sequence

import numpy as np

from silowf.io.dump_frame import DumpFrame
from silowf.io.dumps import DumpReader
from silowf.io.foreign import to_si, unscale

__all__ = ["FrameSource"]


class FrameSource:
    """Frames of ``paths`` (renamed with ``names``) in timestep order; ``path`` is the first file
    (named in messages), ``dropped`` collects the readers' dropped truncated frames."""

    def __init__(self, paths: Sequence[Path], names: list[str] | None, *, convert_units: bool = False,
                 on_frame=None):
        self.paths = [Path(p) for p in paths]
        self.names = names
        self.convert_units = convert_units
        self.on_frame = on_frame  # called with each frame yielded (progress)
        self.dropped: list[dict] = []
        self._readers: list[DumpReader] = []
        groups: dict[int, list[Path]] = {}
        for p in self.paths:
            groups.setdefault(_first_step(p), []).append(p)
        self.groups = [groups[k] for k in sorted(groups)]
        self.path = self.paths[0]

    def _open(self, p: Path) -> DumpReader:
        rd = DumpReader(p, self.names)
        self._readers.append(rd)
        return rd

    def frames(self) -> Iterator[DumpFrame]:
        for group in self.groups:
            readers = [self._open(p) for p in group]
            try:
                its = [rd.frames() for rd in readers]
                while True:
                    parts = [next(it, None) for it in its]
                    if all(fr is None for fr in parts):
                        break
                    missing = [rd.path for rd, fr in zip(readers, parts) if fr is None]
                    if missing:
                        fr = next(fr for fr in parts if fr is not None)
                        raise fr.error(f"no frame of timestep {fr.step} in {missing[0]} (the per-rank "
                                       "files of one run must hold the same timesteps)")
                    fr = _join(parts) if len(parts) > 1 else parts[0]
                    to_si(fr, self.convert_units)
                    unscale(fr)
                    if self.on_frame is not None:
                        self.on_frame(fr)
                    yield fr
            finally:
                for rd in readers:
                    self.dropped.extend(rd.dropped)
                    rd.close()
                    if rd in self._readers:  # close() may have run first
                        self._readers.remove(rd)

    def close(self) -> None:
        for rd in self._readers:
            rd.close()
        self._readers = []


def _first_step(path: Path) -> int:
    with DumpReader(path, validate=False) as rd:
        h = rd._scan_header(0, 0)
    return h.step if h is not None and not isinstance(h, str) else -1


def _join(parts: list[DumpFrame]) -> DumpFrame:
    """The rows of the same timestep from several rank files as one frame."""
    first = parts[0]
    for fr in parts[1:]:
        if fr.step != first.step:
            raise fr.error(f"timestep {fr.step} where {first.path} has {first.step} (the per-rank files "
                           "of one run must hold the same timesteps)")
        if fr.names != first.names:
            raise fr.error(f"columns {' '.join(fr.names)} differ from {first.path}'s")
    data = {k: np.concatenate([np.asarray(fr.data[k]) for fr in parts]) for k in first.names}
    joined = DumpFrame(first.path, first.index, first.step, first.kind, sum(fr.n for fr in parts),
                       list(first.names), data, box=first.box, time=first.time, offset=first.offset,
                       reader=None, units=first.units)
    if joined.kind == "atoms" and "id" in data and joined.n:
        ids = np.sort(np.asarray(data["id"], np.int64))
        dup = np.flatnonzero(ids[1:] == ids[:-1])
        if dup.size:
            raise first.error(f"atom id {int(ids[dup[0]])} in two of the per-rank files")
    return joined
