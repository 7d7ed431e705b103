"""Particles as an H5MD 1.1 file (``particles.h5md``), the layout that ``docs/formats.md`` maps silowf's trajectory to.

One particle group ``/particles/grains`` with all N grains in every stored frame (H5MD's way of a varying
particle number): the time-dependent element ``id`` holds the grain id where the grain is present and the
fill value -1 where it is not (its position and the other values are NaN there). ``step`` and ``time`` are
stored once, in ``position``, and hard-linked into every other time-dependent element (and ``box/edges``), as
H5MD requires. Units follow H5MD's ``units`` module (system ``SI``, strings such as ``"m s-1"``).
Standard elements: ``position``, ``velocity``, ``mass``, ``id``, ``box``; from the draft proposal 104
``orientation`` (the quaternion, scalar first); silowf's own: ``angular_velocity``, ``axis``, ``diameter``,
``length``, ``volume``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Sequence

import h5py
import numpy as np

from silowf import __version__
from silowf.export.particles import TrajectoryInfo, fill_axis
from silowf.io.trajectory import open_trajectory

#: Trajectory dataset -> (H5MD element, H5MD unit string) for the time-dependent per-grain data.
TIME_DEPENDENT = {"position": ("position", "m"), "velocity": ("velocity", "m s-1"),
                  "angular_velocity": ("angular_velocity", "rad s-1"), "axis": ("axis", None),
                  "quaternion": ("orientation", None)}
#: ``/grains`` dataset -> H5MD unit string, stored as time-independent elements of the same name.
STATIC = {"mass": "kg", "diameter": "m", "length": "m", "volume": "m+3"}
FILL_ID = -1


def _element(group: h5py.Group, name: str, shape: tuple[int, ...], dtype, unit: str | None,
             clock: h5py.Group | None, fillvalue=None) -> h5py.Dataset:
    """A time-dependent element: an empty ``value`` of ``shape`` (frames first, one chunk per frame) plus
    ``step``/``time`` (hard links to ``clock``'s; none when ``clock`` is None); returns ``value``."""
    el = group.create_group(name)
    value = el.create_dataset("value", shape=shape, dtype=dtype, chunks=(1, *shape[1:]), fillvalue=fillvalue)
    if unit:
        value.attrs["unit"] = unit
    if clock is not None:
        el["step"], el["time"] = clock["step"], clock["time"]
    return value


def write_particles(path: Path, info: TrajectoryInfo, frames: Sequence[int],
                    on_frame: Callable[[], None] | None = None) -> list[Path]:
    """Write the selected frames of ``info``'s trajectory to ``path``, one frame at a time (``on_frame()``
    after each: progress); returns ``[path]``. A rod's missing axis is R(q) e_x, as in the other formats
    (:mod:`silowf.export.particles`)."""
    sel = list(frames)
    with open_trajectory(info.path) as src, h5py.File(path, "w") as h5:
        meta = h5.create_group("h5md")
        meta.attrs["version"] = np.array([1, 1], dtype=np.int32)
        meta.create_group("author").attrs["name"] = "unknown (written by silowf export)"
        creator = meta.create_group("creator")
        creator.attrs["name"], creator.attrs["version"] = "silowf", __version__
        units = meta.create_group("modules/units")
        units.attrs["version"], units.attrs["system"] = np.array([1, 0], dtype=np.int32), "SI"
        grains = h5.create_group("particles/grains")
        fr = src["frames"]
        position = _element(grains, "position", (len(sel), *fr["position"].shape[1:]), fr["position"].dtype, "m",
                            None)
        pos = grains["position"]
        pos.create_dataset("step", data=info.steps[sel])
        pos.create_dataset("time", data=info.times_s[sel]).attrs["unit"] = "s"
        values = {"position": position}
        for name, (element, unit) in TIME_DEPENDENT.items():
            if name != "position" and name in fr:
                values[name] = _element(grains, element, (len(sel), *fr[name].shape[1:]), fr[name].dtype, unit, pos)
        gid = src["grains/id"][()]
        ids = _element(grains, "id", (len(sel), gid.size), np.int64, None, pos, fillvalue=FILL_ID)
        for row, k in enumerate(sel):
            rows = {name: fr[name][k] for name in values}
            fill_axis(rows)
            for name, value in values.items():
                value[row] = rows[name]
            ids[row] = np.where(fr["present"][k], gid, FILL_ID)
            if on_frame is not None:
                on_frame()
        for name, unit in STATIC.items():
            grains.create_dataset(name, data=src[f"grains/{name}"][()]).attrs["unit"] = unit
        box = grains.create_group("box")
        box.attrs["dimension"] = np.int32(3)
        box.attrs["boundary"] = np.array([b"none"] * 3, dtype="S8")  # a closed silo: no periodic axis
        if "box" in fr:
            bounds = fr["box"][sel]
            edges = _element(box, "edges", (len(sel), *bounds.shape[1:2]), bounds.dtype, "m", pos)
            edges[...] = bounds[:, :, 1] - bounds[:, :, 0]
            box["edges"].attrs["description"] = ("upper minus lower BOX BOUNDS of each frame (lower: /frames/box of "
                                                 "the trajectory)")
    return [path]
