"""``silowf fields DUMP… -o OUT.h5``: coarse-grained fields straight from dumps silowf did not write.

The dumps are converted (:func:`silowf.io.convert_dumps`, with the :class:`~silowf.io.foreign.DumpOptions`)
into a trajectory in a temporary folder beside ``OUT`` (removed afterwards), then each requested
frame is coarse-grained on a user grid into ``OUT`` (+ ``.xdmf``), layout as ``docs/cg.md``; both
are written in that folder and renamed into place only when complete.

Grid: ``xyz`` — the box ``--bounds x0,x1,y0,y1,z0,z1`` [m], default the extent of the grains (and wall
contact points) in the chosen frames plus the kernel cutoff on every side (so that the fields hold all
the mass and wall force);
``rz`` — about the vertical axis through ``--axis X,Y`` [m] (default the centre of the xy bounds),
``r_max`` the largest distance from the axis to the xy bounds (default: the farthest grain plus the
cutoff) and z from the bounds.  Frames: ``--times`` (s; needs times: ``ITEM: TIME`` or ``--dt``),
default every frame.  Width w default L/4 (L: the largest grain length; spheres: diameter),
spacing default w/2.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from silowf.errors import InputError
from silowf.io.foreign import DumpOptions
from silowf.io.frame_progress import CountProgress, FrameProgress
from silowf.rundir import TRAJECTORY

__all__ = ["GridSpec", "compute_dump_fields"]


@dataclass(frozen=True)
class GridSpec:
    """The user's grid: ``kind`` ``"xyz"`` or ``"rz"``, ``bounds`` (x0, x1, y0, y1, z0, z1) [m] or
    None, ``axis`` (X, Y) [m] of the (r, z) grid or None, ``width`` / ``spacing`` [m] or None."""

    kind: str = "xyz"
    bounds: tuple[float, ...] | None = None
    axis: tuple[float, float] | None = None
    width: float | None = None
    spacing: float | None = None


def compute_dump_fields(dumps: Sequence[Path], out: Path, grid: GridSpec, *, contacts: Sequence[Path] = (),
                        options: DumpOptions | None = None, times=None, kernel: str = "gaussian",
                        nthreads: int = 0) -> Path:
    """Fields of ``dumps`` (+ ``contacts`` local dumps: paths of pair contacts, or
    :class:`~silowf.io.foreign.ContactDump` of either role) into ``out``; returns ``out``."""
    from silowf.io import convert_dumps

    out = Path(out)
    with tempfile.TemporaryDirectory(prefix=".silowf-fields-", dir=out.parent) as tmp:
        traj_path = Path(tmp) / TRAJECTORY
        convert_dumps(list(dumps), traj_path, contact_paths=list(contacts), options=options,
                      on_frame=FrameProgress("fields", list(dumps)))
        staged = Path(tmp) / out.name  # renamed over OUT (and its .xdmf) only once complete
        _coarse_grain(traj_path, staged, grid, times, kernel, nthreads)
        os.replace(staged.with_suffix(".xdmf"), out.with_suffix(".xdmf"))
        os.replace(staged, out)
        return out


def _coarse_grain(traj_path: Path, out: Path, spec: GridSpec, times, kernel: str, nthreads: int) -> Path:
    import h5py

    from cg.compute import CoarseGraining
    from cg.fields import FORMAT, FORMAT_VERSION, write_xdmf
    from cg.grids import AxisymmetricGrid, CartesianGrid, fields_nbytes
    from cg.kernels import Kernel
    from cg.run_fields import MEMORY_FRACTION, Trajectory, _gib, _time_plan, available_memory_bytes

    traj = Trajectory(traj_path)
    try:
        L = float(np.nanmax(traj.length)) if np.any(np.isfinite(traj.length)) else math.nan
        if spec.width is None and not L > 0:
            raise InputError("--width: the dumps give no grain size (no radius column); give --width in m")
        w = float(spec.width) if spec.width is not None else L / 4.0
        h = float(spec.spacing) if spec.spacing is not None else w / 2.0
        ker = Kernel(kernel, w, 4.0)
        plan = [(f"t_{k:02d}", [f], float(traj.time[f])) for k, f in enumerate(range(traj.n_frames))] \
            if times is None else [(f"{p.kind}_{k:02d}", p.frames, p.time)
                                   for k, p in enumerate(sorted(_time_plan(traj, times), key=lambda p: p.time))]
        used = sorted({f for _, frames, _ in plan for f in frames})
        lo, hi = _extent(traj, used)
        rc = ker.cutoff
        if spec.kind == "rz":
            g = _rz_grid(spec, lo, hi, rc, h, traj, used, AxisymmetricGrid)
            axis = np.array([*(spec.axis if spec.axis is not None else _xy_centre(spec, lo, hi)), 0.0])
        else:
            b = spec.bounds
            lower = np.array([b[0], b[2], b[4]]) if b is not None else lo - rc
            upper = np.array([b[1], b[3], b[5]]) if b is not None else hi + rc
            g = CartesianGrid.from_spacing(lower, upper, h)
            axis = np.zeros(3)
        nodes = float(np.prod(g.shape))
        need = fields_nbytes(nodes, max(len(fr) for _, fr, _ in plan) + 1)
        avail = available_memory_bytes()
        if not need <= MEMORY_FRACTION * avail:
            raise InputError(f"--width {w:.3g} m, --spacing {h:.3g} m: the {spec.kind} grid ({nodes:.3g} nodes) "
                             f"needs about {_gib(need)}, more than {MEMORY_FRACTION:.0%} of the {_gib(avail)} "
                             "available; use a larger --width or --spacing, or smaller --bounds")
        cgc = CoarseGraining(g, ker, nthreads=nthreads)
        entries = []
        with h5py.File(out, "w") as h5:
            h5.attrs["format"] = FORMAT
            h5.attrs["format_version"] = FORMAT_VERSION
            h5.attrs["source_run_hash"] = ""
            h5.attrs["source_dumps"] = [str(p) for p in _sources(traj_path)]
            h5.attrs["grain_length_m"] = L
            h5.attrs["grain_shape"] = traj.shape
            h5.attrs["width_rule"] = "L/4 (L = tip-to-tip length; spheres: L = d)" if spec.width is None else "user"
            h5.attrs["grid_axis_m"] = axis[:2] if spec.kind == "rz" else []
            for k2, v in ker.attrs().items():
                h5.attrs[k2] = v
            done = CountProgress("fields", "snapshot", len(plan))
            for name, frames, _ in plan:
                done.step()
                fl = _fields(cgc, traj, frames, axis)
                fl.to_hdf5(h5, name=f"snapshots/{name}")
                entries.append((f"snapshots/{name}", fl))
            h5.attrs["snapshots"] = [e[0].split("/")[1] for e in entries]
        write_xdmf(out, entries)
        return out
    finally:
        traj.close()


def _fields(cgc, traj, frames: list[int], axis: np.ndarray):
    from cg.regions import time_average

    per = []
    for f in frames:
        pos, vel, ax = traj.frame(f)
        contacts, walls = traj.contacts(f)
        pos = pos - axis
        if contacts is not None and contacts.contact_point is not None:
            contacts.contact_point = contacts.contact_point - axis
        if walls is not None:
            walls.contact_point = walls.contact_point - axis
        src = {"trajectory": "dumps", "frame": int(f), "step": int(traj.step[f])}
        per.append(cgc.compute(pos, vel, traj.mass, traj.volume, ax, contacts, walls,
                               time=float(traj.time[f]), source=src))
    if len(per) == 1:
        return per[0]
    fl = time_average(per)
    fl.time_window = (float(traj.time[frames[0]]), float(traj.time[frames[-1]]))
    return fl


def _points(traj, f: int) -> np.ndarray:
    """Where frame ``f`` puts kernels [m]: the grains' centres and the wall contacts' points (up to a
    grain radius beyond the centres: default bounds from the centres alone would cut their kernels)."""
    pos = traj.frame(f)[0]
    walls = traj.contacts(f)[1]
    return pos if walls is None or not len(walls) else np.vstack([pos, walls.contact_point])


def _extent(traj, frames: list[int]) -> tuple[np.ndarray, np.ndarray]:
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for f in frames:
        pos = _points(traj, f)
        ok = np.isfinite(pos).all(axis=1)
        if ok.any():
            lo = np.minimum(lo, pos[ok].min(axis=0))
            hi = np.maximum(hi, pos[ok].max(axis=0))
    if not np.all(np.isfinite(lo)):
        raise InputError("fields: no grain is present in the chosen frames (nothing to coarse-grain)")
    return lo, hi


def _xy_centre(spec: GridSpec, lo, hi) -> tuple[float, float]:
    b = spec.bounds
    if b is not None:
        return 0.5 * (b[0] + b[1]), 0.5 * (b[2] + b[3])
    return 0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])


def _rz_grid(spec: GridSpec, lo, hi, rc, h, traj, frames, grid_cls):
    ax, ay = spec.axis if spec.axis is not None else _xy_centre(spec, lo, hi)
    b = spec.bounds
    if b is not None:
        r_max = max(abs(b[0] - ax), abs(b[1] - ax), abs(b[2] - ay), abs(b[3] - ay))
        z0, z1 = b[4], b[5]
    else:
        r_max = 0.0
        for f in frames:
            pos = _points(traj, f)
            r = np.hypot(pos[:, 0] - ax, pos[:, 1] - ay)
            if np.isfinite(r).any():
                r_max = max(r_max, float(np.nanmax(r)))
        r_max += rc
        z0, z1 = lo[2] - rc, hi[2] + rc
    return grid_cls.from_spacing(r_max, z0, z1, h)


def _sources(traj_path: Path) -> list[str]:
    import h5py

    with h5py.File(traj_path, "r") as f:
        return [str(s.decode() if isinstance(s, bytes) else s) for s in f.attrs["source_files"]]


def parse_bounds(text: str) -> tuple[float, ...]:
    """argparse type of ``--bounds``: six finite numbers x0,x1,y0,y1,z0,z1 [m] with x0 < x1 etc."""
    try:
        v = tuple(float(x) for x in text.split(","))
    except ValueError:
        v = ()
    if len(v) != 6 or not all(math.isfinite(x) for x in v) or not (v[0] < v[1] and v[2] < v[3] and v[4] < v[5]):
        import argparse

        raise argparse.ArgumentTypeError(f"{text!r}: expected x0,x1,y0,y1,z0,z1 in m, finite, each lower < upper")
    return v


def parse_axis(text: str) -> tuple[float, float]:
    """argparse type of ``--axis``: X,Y [m] of the vertical axis of an (r, z) grid."""
    try:
        v = tuple(float(x) for x in text.split(","))
    except ValueError:
        v = ()
    if len(v) != 2 or not all(math.isfinite(x) for x in v):
        import argparse

        raise argparse.ArgumentTypeError(f"{text!r}: expected X,Y in m (the vertical axis of the (r, z) grid)")
    return v
