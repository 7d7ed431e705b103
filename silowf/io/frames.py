"""A ``trajectory.h5`` read lazily, one frame at a time: :class:`TrajectoryFrames` (``silowf.Run.frames``).

The file is opened and its layout checked by :func:`silowf.io.h5read.open_trajectory`; only the per-grain
table (``/grains``), the frame times and steps are read then. Each :class:`Frame` is read from the file when it
is asked for (``frames[k]``, iteration), so a trajectory larger than the memory can be walked through.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

from silowf.io.h5read import open_trajectory, read_errors

__all__ = ["Frame", "TrajectoryFrames"]


@dataclass(frozen=True)
class Frame:
    """One frame of a trajectory (``docs/formats.md``): per grain, rows in the order of ``/grains``.

    ``present`` is False for a grain not in the engine's dump of this frame (not inserted yet, or removed after
    it left the silo); its rows hold what the file stores there. ``angular_velocity``, ``axis``, ``quaternion``
    and ``box`` are None where the file has no such dataset; ``contacts`` (None: no contacts stored) holds this
    frame's contact rows (``i``, ``j`` grain rows, ``j = -1`` for a wall; ``force``; ``contact_point``, …).

    Units: ``time_s`` s; ``position`` (N, 3) m; ``velocity`` (N, 3) m/s; ``angular_velocity`` (N, 3) rad/s;
    ``axis`` (N, 3) unit vectors; ``quaternion`` (N, 4) dimensionless; ``box`` (3, 2 or 3) m;
    ``contacts["force"]`` N, ``contacts["contact_point"]`` m.
    """

    index: int
    step: int
    time_s: float
    position: np.ndarray = field(repr=False)
    velocity: np.ndarray = field(repr=False)
    present: np.ndarray = field(repr=False)
    angular_velocity: np.ndarray | None = field(default=None, repr=False)
    axis: np.ndarray | None = field(default=None, repr=False)
    quaternion: np.ndarray | None = field(default=None, repr=False)
    box: np.ndarray | None = field(default=None, repr=False)
    contacts: dict[str, np.ndarray] | None = field(default=None, repr=False)


#: the optional per-frame datasets of the layout, read into :class:`Frame` where the file has them
_OPTIONAL = ("angular_velocity", "axis", "quaternion", "box")


class TrajectoryFrames:
    """The frames of a ``trajectory.h5``, read one at a time: ``len(frames)``, ``frames[k]`` (a :class:`Frame`;
    negative ``k`` counts from the end), ``for frame in frames``, ``frames.times_s``; ``frames.grains`` the
    per-grain table (``id``, ``mass``, ``volume``, ``length``, ``diameter``, …) read when the file is opened.

    The file stays open (read-only) until :meth:`close` or the end of a ``with`` block. A file that is not a
    silowf trajectory, or a frame that cannot be read, raises :class:`~silowf.errors.DumpFormatError` naming
    the file (and the frame).

    Units: ``times_s`` s; ``grains["mass"]`` kg, ``grains["volume"]`` m^3, ``grains["length"]`` and
    ``grains["diameter"]`` m; each frame's as in :class:`Frame`.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self._h5 = open_trajectory(self.path)
        try:
            with read_errors(self.path, "/grains and /frames/time"):
                self.grains = {name: ds[()] for name, ds in self._h5["grains"].items()}
                self._times = self._h5["frames/time"][()].astype(float)
                self._steps = self._h5["frames/step"][()]
        except BaseException:
            self._h5.close()
            raise
        self._times.setflags(write=False)
        self._steps.setflags(write=False)

    @property
    def times_s(self) -> np.ndarray:
        """The frames' simulated times [s] (read-only; NaN where the dumps gave no time)."""
        return self._times

    @property
    def steps(self) -> np.ndarray:
        """The frames' engine timesteps (read-only)."""
        return self._steps

    @property
    def n_grains(self) -> int:
        """Grains (rows) in every frame."""
        return int(self.grains["id"].shape[0])

    def __len__(self) -> int:
        return int(self._times.shape[0])

    def __getitem__(self, k: int) -> Frame:
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
            raise TypeError(f"frames[{k!r}]: a frame number (int) is expected; iterate for every frame")
        n = len(self)
        f = int(k) + n if k < 0 else int(k)
        if not 0 <= f < n:
            raise IndexError(f"frame {k} out of range ({n} frames in {self.path})")
        if not self._h5:
            raise ValueError(f"{self.path}: the trajectory was closed")
        fr = self._h5["frames"]
        with read_errors(self.path, f"frame {f}"):
            optional = {name: fr[name][f] for name in _OPTIONAL if name in fr}
            return Frame(index=f, step=int(self._steps[f]), time_s=float(self._times[f]),
                         position=fr["position"][f], velocity=fr["velocity"][f],
                         present=fr["present"][f].astype(bool), contacts=self._contacts(f), **optional)

    def __iter__(self) -> Iterator[Frame]:
        for f in range(len(self)):
            yield self[f]

    def _contacts(self, f: int) -> dict[str, np.ndarray] | None:
        """Frame ``f``'s rows of ``/contacts`` (every dataset but ``offset``); None if the file has none."""
        if "contacts" not in self._h5:
            return None
        c = self._h5["contacts"]
        a, b = (int(v) for v in c["offset"][f:f + 2])
        return {name: ds[a:b] for name, ds in c.items() if name != "offset"}

    def close(self) -> None:
        """Close the file; later frame reads raise ValueError."""
        self._h5.close()

    def __enter__(self) -> TrajectoryFrames:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        span = f", {self._times[0]:.4g} to {self._times[-1]:.4g} s" if len(self) else ""
        return f"TrajectoryFrames({str(self.path)!r}, frames={len(self)}{span}, grains={self.n_grains})"
