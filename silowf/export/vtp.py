"""Particles as a ParaView collection ``particles.pvd`` of one ``.vtp`` (VTK PolyData) per frame.

Each frame file ``particles/frame_<index>.vtp`` (the frame's row in the trajectory, six digits) holds the
present grains as vertices with the point arrays of :mod:`silowf.export.particles` and the field data
``TimeValue`` [s]; the ``.pvd`` gives each file its time, so ParaView plays them as one time series and
OVITO reads them as a particle trajectory.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

from silowf.export.particles import ParticleFrame
from silowf.export.vtkxml import write_pvd, write_polydata


def write_particles(pvd_path: Path, frames: Iterable[ParticleFrame]) -> list[Path]:
    """Write the frame files into the folder named like ``pvd_path`` without ``.pvd``, then the ``.pvd``;
    returns every path written."""
    folder = pvd_path.with_suffix("")
    folder.mkdir()
    written, entries = [], []
    for fr in frames:
        path = folder / f"frame_{fr.index:06d}.vtp"
        write_polydata(path, fr.points, fr.arrays, field={"TimeValue": fr.time_s})
        written.append(path)
        entries.append((fr.time_s, f"{folder.name}/{path.name}"))
    return [*written, write_pvd(pvd_path, entries)]
