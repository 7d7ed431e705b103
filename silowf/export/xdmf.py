"""Particles as an XDMF 3 temporal collection (``particles.xdmf``) over an HDF5 file written next to it.

``particles.h5`` holds one group per exported frame, ``/frames/<index>`` (the frame's row in the trajectory,
six digits), with the present grains only: ``position`` (n, 3) [m] and the point arrays of
:mod:`silowf.export.particles` (each with a ``unit`` attribute), and the attributes ``time_s`` and
``step``. The trajectory itself is not referenced in place: its absent grains are NaN rows, which a
viewer would draw (or trip over) at NaN. ParaView opens the XDMF with its XDMF 3 reader; each grid is a
``Polyvertex`` topology (one vertex per grain), vectors are ``Vector`` attributes and the quaternion a
4-component ``Matrix`` attribute (ParaView shows it as a 4-component array).
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

import h5py
import numpy as np

from silowf import __version__
from silowf.export.particles import POINT_UNITS, ParticleFrame

#: The ``format`` attribute of ``particles.h5``.
FORMAT = "silowf-particles-export"
_NUMBER = {"f": ("Float", 8), "i": ("Int", 8), "u": ("UInt", 1)}


def _attribute_type(values: np.ndarray) -> str:
    comps = 1 if values.ndim == 1 else values.shape[1]
    return {1: "Scalar", 3: "Vector"}.get(comps, "Matrix")


def _item(values: np.ndarray, ref: str) -> str:
    number, precision = _NUMBER[values.dtype.kind]
    dims = " ".join(str(s) for s in values.shape)
    return (f'<DataItem Dimensions="{dims}" NumberType="{number}" Precision="{precision}" '
            f'Format="HDF">{ref}</DataItem>')


def write_particles(xdmf_path: Path, h5_path: Path, frames: Iterable[ParticleFrame], source: str) -> list[Path]:
    """Write ``h5_path`` and ``xdmf_path`` (which names it relative to its own folder); returns both.
    ``source``: the ``source`` attribute of ``h5_path`` (the trajectory, or the dumps it was read from)."""
    grids: list[str] = []
    with h5py.File(h5_path, "w") as h5:
        h5.attrs["format"] = FORMAT
        h5.attrs["silowf_version"] = __version__
        h5.attrs["source"] = str(source)
        for fr in frames:
            name = f"frames/{fr.index:06d}"
            grp = h5.create_group(name)
            grp.attrs["time_s"], grp.attrs["step"] = fr.time_s, fr.step
            pos = grp.create_dataset("position", data=np.asarray(fr.points, np.float64))
            pos.attrs["unit"] = "m"
            n = int(fr.points.shape[0])
            lines = [f'   <Grid Name="frame_{fr.index:06d}" GridType="Uniform">',
                     f'    <Time Value="{fr.time_s:.17g}"/>',
                     f'    <Topology TopologyType="Polyvertex" NumberOfElements="{n}" NodesPerElement="1"/>',
                     f'    <Geometry GeometryType="XYZ">{_item(pos[()], f"{h5_path.name}:/{name}/position")}'
                     "</Geometry>"]
            for aname, values in fr.arrays.items():
                ds = grp.create_dataset(aname, data=values)
                ds.attrs["unit"] = POINT_UNITS[aname]
                lines.append(f'    <Attribute Name="{aname}" AttributeType="{_attribute_type(values)}" '
                             f'Center="Node">{_item(values, f"{h5_path.name}:/{name}/{aname}")}</Attribute>')
            lines.append("   </Grid>")
            grids.append("\n".join(lines))
    text = ['<?xml version="1.0" ?>', '<Xdmf Version="3.0">', " <Domain>",
            '  <Grid Name="particles" GridType="Collection" CollectionType="Temporal">', *grids,
            "  </Grid>", " </Domain>", "</Xdmf>", ""]
    xdmf_path.write_text("\n".join(text), encoding="utf-8")
    return [xdmf_path, h5_path]
