"""The grains of a ``trajectory.h5`` frame by frame, as the point sets the exporters write.

Only the grains ``present`` in a frame are points of that frame (grains that left the silo are dropped, not
drawn at NaN), so the number of points changes over time. Point data (SI units, see :data:`POINT_UNITS`):
``id``, ``radius`` (d/2), ``diameter``, ``length`` (tip to tip; = d for spheres), ``mass``, ``velocity``,
``angular_velocity`` (where the file has them), and for rods ``axis`` (unit vector along the rod) and
``quaternion`` (w, x, y, z; rotates e_x onto ``axis``; superquadrics and rods of engines that dump it).
Where a frame has a rod's quaternion but not its axis (a LIGGGHTS bodies dump with ``quat`` but no
``ex_space``), ``axis`` is R(q) e_x (:func:`axis_of_quaternion`; for LIGGGHTS multisphere bodies that is
``ex_space``, the rod's long axis).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np

from silowf.io.trajectory import open_trajectory

#: Unit of every point array the exporters write ("1": dimensionless or an index).
POINT_UNITS = {"id": "1", "radius": "m", "diameter": "m", "length": "m", "mass": "kg", "velocity": "m/s",
               "angular_velocity": "rad/s", "axis": "1", "quaternion": "1"}
#: Per-frame datasets of ``/frames`` exported when the file has them, in this order.
FRAME_ARRAYS = ("velocity", "angular_velocity", "axis", "quaternion")


@dataclass(frozen=True)
class ParticleFrame:
    """One frame: ``points`` (n, 3) centres of mass [m] of the n present grains; ``arrays`` point data
    (SI, :data:`POINT_UNITS`); ``time_s`` [s] the frame's simulation time, ``step`` its engine timestep,
    ``index`` its row in the trajectory."""

    index: int
    step: int
    time_s: float
    points: np.ndarray
    arrays: dict[str, np.ndarray]


@dataclass(frozen=True)
class TrajectoryInfo:
    """What the exporters need to know of a trajectory before reading its frames."""

    path: Path
    n_frames: int
    times_s: np.ndarray  # (F,) [s]; NaN where the dump had no time and dt was unknown
    steps: np.ndarray  # (F,)


def time_values(info: TrajectoryInfo, frames: Sequence[int]) -> list[float]:
    """The time [s] ParaView shows for each selected frame: ``/frames/time``, or the engine timestep
    number where that is NaN (a dump without ``ITEM: TIME`` converted without dt)."""
    return [float(info.times_s[k]) if math.isfinite(info.times_s[k]) else float(info.steps[k]) for k in frames]


def inspect(path: Path) -> TrajectoryInfo:
    """Open and check ``path`` (DumpFormatError naming it if it is not a silowf trajectory)."""
    with open_trajectory(path) as f:
        fr = f["frames"]
        return TrajectoryInfo(path=Path(path), n_frames=int(fr["step"].shape[0]), times_s=fr["time"][()],
                              steps=fr["step"][()])


def axis_of_quaternion(q: np.ndarray) -> np.ndarray:
    """R(q) e_x for unit quaternions (w, x, y, z), one per row of ``q`` (n, 4); NaN rows stay NaN."""
    w, x, y, z = np.asarray(q, np.float64).T
    return np.column_stack([1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)])


def fill_axis(arrays: dict[str, np.ndarray]) -> None:
    """``axis`` = R(q) e_x on the rows that have a quaternion and no axis."""
    if "axis" not in arrays or "quaternion" not in arrays:
        return
    ax = arrays["axis"]
    gap = ~np.isfinite(ax).all(axis=1) & np.isfinite(arrays["quaternion"]).all(axis=1)
    if gap.any():
        ax = ax.copy()
        ax[gap] = axis_of_quaternion(arrays["quaternion"][gap])
        arrays["axis"] = ax


def iter_frames(info: TrajectoryInfo, frames: Sequence[int]) -> Iterator[ParticleFrame]:
    """The selected frames, in the order given, reading one frame at a time (memory: one frame)."""
    times = time_values(info, frames)
    with open_trajectory(info.path) as f:
        g, fr = f["grains"], f["frames"]
        diameter = g["diameter"][()]
        static = {"id": g["id"][()], "radius": 0.5 * diameter, "diameter": diameter,
                  "length": g["length"][()], "mass": g["mass"][()]}
        for k, t in zip(frames, times):
            keep = fr["present"][k].astype(bool)
            arrays = {name: values[keep] for name, values in static.items()}
            for name in FRAME_ARRAYS:
                if name in fr:
                    arrays[name] = fr[name][k][keep]
            fill_axis(arrays)
            yield ParticleFrame(index=int(k), step=int(info.steps[k]), time_s=t,
                                points=fr["position"][k][keep], arrays=arrays)


def present_counts(info: TrajectoryInfo, frames: Sequence[int]) -> tuple[int, ...]:
    """The number of grains present (points) in each selected frame."""
    with open_trajectory(info.path) as f:
        present = f["frames/present"]
        return tuple(int(np.count_nonzero(present[k])) for k in frames)
