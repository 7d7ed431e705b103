"""VTK XML files written by hand: PolyData (``.vtp``), ImageData (``.vti``) and the ParaView collection (``.pvd``).

Arrays are stored inline, ``format="binary"`` (base64 of a UInt64 byte count followed by the little-endian
values), which ParaView, VTK and OVITO read without plugins. Multi-component arrays are (n, k) numpy arrays,
k = 3 for vectors, 4 for quaternions, 9 for tensors (row-major, VTK's order); n follows VTK's point order
(x fastest). No compression: DEM floats do not shrink.
"""

from __future__ import annotations

import base64
from pathlib import Path
from typing import Mapping, Sequence
from xml.sax.saxutils import quoteattr

import numpy as np

_VTK_TYPES = {np.dtype("<f8"): "Float64", np.dtype("<f4"): "Float32", np.dtype("<i8"): "Int64",
              np.dtype("<i4"): "Int32", np.dtype("u1"): "UInt8"}
_HEADER = '<VTKFile type="{kind}" version="1.0" byte_order="LittleEndian" header_type="UInt64">'


def _little(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a)
    if a.dtype == bool:
        a = a.astype(np.uint8)
    return np.ascontiguousarray(a, dtype=a.dtype.newbyteorder("<"))


def _data_array(name: str, values: np.ndarray, indent: str, tuples: bool = False) -> str:
    """One ``<DataArray>``; ``tuples``: with its ``NumberOfTuples``, which field data (not sized by the
    points or cells) needs — without it VTK reads the array as empty."""
    a = _little(values)
    vtk_type = _VTK_TYPES.get(a.dtype)
    if vtk_type is None:
        raise TypeError(f"{name}: no VTK type for dtype {a.dtype}")
    ncomp = 1 if a.ndim == 1 else int(np.prod(a.shape[1:]))
    raw = a.tobytes()
    payload = base64.b64encode(np.uint64(len(raw)).astype("<u8").tobytes() + raw).decode("ascii")
    count = f' NumberOfTuples="{a.shape[0]}"' if tuples else ""
    return (f'{indent}<DataArray type="{vtk_type}" Name={quoteattr(name)}{count} NumberOfComponents="{ncomp}" '
            f'format="binary">{payload}</DataArray>')


def _point_data(arrays: Mapping[str, np.ndarray], indent: str) -> list[str]:
    return [f"{indent}<PointData>", *(_data_array(n, a, indent + "  ") for n, a in arrays.items()),
            f"{indent}</PointData>"]


def _field_data(values: Mapping[str, float], indent: str) -> list[str]:
    """Per-dataset scalars (e.g. TimeValue [s], which ParaView shows with the data)."""
    if not values:
        return []
    return [f"{indent}<FieldData>",
            *(_data_array(n, np.array([v], dtype=np.float64), indent + "  ", tuples=True) for n, v in values.items()),
            f"{indent}</FieldData>"]


def write_polydata(path: Path, points: np.ndarray, arrays: Mapping[str, np.ndarray],
                   field: Mapping[str, float] | None = None) -> Path:
    """Write ``points`` ((n, 3) float64, m) as one vertex cell each, with per-point ``arrays``. The field data
    follow the ``<Piece>`` (VTK reads them anywhere in ``<PolyData>``; OVITO recognises a particle file only
    when ``<Piece>`` is the first element in it)."""
    n = int(points.shape[0])
    lines = ['<?xml version="1.0"?>', _HEADER.format(kind="PolyData"), "  <PolyData>",
             f'    <Piece NumberOfPoints="{n}" NumberOfVerts="{n}" NumberOfLines="0" NumberOfStrips="0" '
             'NumberOfPolys="0">',
             *_point_data(arrays, "      "),
             "      <Points>", _data_array("Points", np.asarray(points, np.float64).reshape(n, 3), "        "),
             "      </Points>", "      <Verts>",
             _data_array("connectivity", np.arange(n, dtype=np.int64), "        "),
             _data_array("offsets", np.arange(1, n + 1, dtype=np.int64), "        "),
             "      </Verts>", "    </Piece>", *_field_data(field or {}, "    "), "  </PolyData>", "</VTKFile>", ""]
    path.write_text("\n".join(lines), encoding="ascii")
    return path


def write_imagedata(path: Path, origin: Sequence[float], spacing: Sequence[float], dims: Sequence[int],
                    arrays: Mapping[str, np.ndarray], field: Mapping[str, float] | None = None) -> Path:
    """Write point data on a uniform grid: ``dims`` nodes (nx, ny, nz) from ``origin`` [m] by ``spacing`` [m];
    each array has nx·ny·nz rows, x fastest."""
    extent = " ".join(f"0 {int(d) - 1}" for d in dims)
    o = " ".join(f"{float(v):.17g}" for v in origin)
    s = " ".join(f"{float(v):.17g}" for v in spacing)
    lines = ['<?xml version="1.0"?>', _HEADER.format(kind="ImageData"),
             f'  <ImageData WholeExtent="{extent}" Origin="{o}" Spacing="{s}">',
             *_field_data(field or {}, "    "),
             f'    <Piece Extent="{extent}">', *_point_data(arrays, "      "), "    </Piece>",
             "  </ImageData>", "</VTKFile>", ""]
    path.write_text("\n".join(lines), encoding="ascii")
    return path


def write_pvd(path: Path, entries: Sequence[tuple[float, str]]) -> Path:
    """ParaView collection: one dataset per (time [s], file name relative to ``path``'s folder); datasets at
    the same time are numbered parts of that time step (ParaView loads them as blocks)."""
    rows, parts = [], {}
    for t, f in entries:
        parts[t] = parts.get(t, -1) + 1
        rows.append(f'    <DataSet timestep="{t:.17g}" group="" part="{parts[t]}" file={quoteattr(f)}/>')
    lines = ['<?xml version="1.0"?>', '<VTKFile type="Collection" version="1.0" byte_order="LittleEndian">',
             "  <Collection>", *rows, "  </Collection>", "</VTKFile>", ""]
    path.write_text("\n".join(lines), encoding="ascii")
    return path
