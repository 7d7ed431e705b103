"""Coarse-grained fields (a ``fields.h5`` of ``silowf fields``) as VTK image data: one ``.vti`` per snapshot and
a ``.pvd`` that orders them in time.

- Cartesian grids (``--grid xyz``): the nodes (nx, ny, nz), Cartesian components as stored.
- (r, z) grids (``--grid rz``): the r–z half-plane at θ = 0, drawn as **x = r, y = 0, z = z** (nodes
  (nr, 1, nz), from r = Δr/2: the grid is cell-centred). On that plane the cylindrical basis is the
  Cartesian one (e_r = e_x, e_θ = e_y, e_z = e_z), so a vector ``X`` is written as the in-plane vector
  (X_r, 0, X_z), with its azimuthal component as the scalar ``X_theta``, and a tensor's 9 components
  (r, θ, z) × (r, θ, z) are its Cartesian components on that plane. ParaView's Glyph and Stream Tracer
  then see v_z as vertical; its Reflect filter (plane X) draws the full silo section.

Every field keeps its ``fields.h5`` name and SI unit (``docs/cg.md``); ``mask`` is 0/1. Each ``.vti`` has the
field data ``TimeValue`` [s] (the snapshot time; mid-window for a time average).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import h5py
import numpy as np

from cg.fields import FIELD_INFO, FORMAT
from silowf.errors import InputError
from silowf.export.vtkxml import write_imagedata, write_pvd

#: Suffix of the scalar holding a vector's azimuthal component on (r, z) grids (as in ``cg.netcdf``).
THETA_SUFFIX = "_theta"


@dataclass(frozen=True)
class FieldSnapshot:
    """One snapshot on VTK's uniform grid: ``dims`` nodes (nx, ny, nz) from ``origin`` [m] by ``spacing``
    [m]; ``arrays`` point data (x fastest); ``time_s`` [s]."""

    name: str
    time_s: float
    origin: tuple[float, float, float]
    spacing: tuple[float, float, float]
    dims: tuple[int, int, int]
    arrays: dict[str, np.ndarray]


def is_fields_file(path: Path) -> bool:
    """True for an HDF5 file whose ``format`` attribute is ``silowf fields``' own."""
    try:
        with h5py.File(path, "r") as h5:
            return str(h5.attrs.get("format", "")) == FORMAT
    except (OSError, ValueError):
        return False


def _step(coords: np.ndarray, path: Path, axis: str) -> float:
    if coords.size < 2:
        return 1.0
    d = np.diff(coords)
    if not np.allclose(d, d[0], rtol=1e-9, atol=0.0):
        raise InputError(f"{path}: grid/{axis} is not uniformly spaced; only silowf's uniform grids export")
    return float(d[0])


def _snapshot(path: Path, name: str, grp: h5py.Group) -> FieldSnapshot:
    at = grp.attrs
    time = (float(np.mean(at["time_window_s"])) if "time_window_s" in at
            else float(at["time_s"]) if "time_s" in at else math.nan)
    rz = str(at.get("grid", "")) == "rz"
    axes = ("r", "z") if rz else ("x", "y", "z")
    coords = {a: grp[f"grid/{a}"][()] for a in axes}
    if rz:
        origin = (coords["r"][0], 0.0, coords["z"][0])
        dr = _step(coords["r"], path, "r")
        spacing = (dr, dr, _step(coords["z"], path, "z"))
        dims = (coords["r"].size, 1, coords["z"].size)
    else:
        origin = tuple(float(coords[a][0]) for a in axes)
        spacing = tuple(_step(coords[a], path, a) for a in axes)
        dims = tuple(coords[a].size for a in axes)
    n = int(np.prod(dims))
    arrays: dict[str, np.ndarray] = {}
    for field in FIELD_INFO:
        if field not in grp:
            continue
        a = grp[field][()]  # (nz, [ny,] nx|nr, components...): flattened, x fastest
        comps = a.shape[len(axes):]
        flat = a.reshape(n, -1) if comps else a.reshape(n)
        if rz and comps == (3,):
            arrays[field] = np.column_stack([flat[:, 0], np.zeros(n), flat[:, 2]])
            arrays[field + THETA_SUFFIX] = np.ascontiguousarray(flat[:, 1])
        else:
            arrays[field] = flat
    return FieldSnapshot(name, time, tuple(map(float, origin)), tuple(map(float, spacing)),
                         tuple(map(int, dims)), arrays)


def read_snapshots(path: Path) -> list[FieldSnapshot]:
    """Every snapshot of a fields file, in time order (``snapshots`` attribute, else the root group)."""
    try:
        with h5py.File(path, "r") as h5:
            names = [str(s) for s in h5.attrs.get("snapshots", [])]
            snaps = ([_snapshot(path, n, h5[f"snapshots/{n}"]) for n in names] if names
                     else [_snapshot(path, path.stem, h5)])
    except (KeyError, OSError, ValueError) as e:  # a group or dataset silowf fields writes is missing or unreadable
        raise InputError(f"{path}: not a complete fields file of 'silowf fields' ({e}); compute the fields "
                         "again") from None
    return sorted(snaps, key=lambda s: (math.isnan(s.time_s), s.time_s))


def write_fields(pvd_path: Path, snapshots: Iterable[FieldSnapshot]) -> list[Path]:
    """``<pvd_path minus .pvd>/<snapshot>.vti`` for each snapshot, then the ``.pvd``; snapshots at the same
    time become parts of one time step. Returns every path written."""
    folder = pvd_path.with_suffix("")
    folder.mkdir()
    written, entries = [], []
    for s in snapshots:
        path = write_imagedata(folder / f"{s.name}.vti", s.origin, s.spacing, s.dims, s.arrays,
                               field={"TimeValue": s.time_s})
        written.append(path)
        entries.append((s.time_s, f"{folder.name}/{path.name}"))
    return [*written, write_pvd(pvd_path, entries)]
