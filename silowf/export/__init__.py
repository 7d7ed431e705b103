"""``silowf export``: particles and fields in formats ParaView and OVITO open (see ``docs/export.md``).

Particles of a ``trajectory.h5`` (only the grains present in each frame):

- ``xdmf``: ``particles.xdmf``, an XDMF 3 temporal collection over ``particles.h5`` written next to it
  (:mod:`silowf.export.xdmf`);
- ``vtp``: ``particles.pvd``, a ParaView collection of ``particles/frame_<index>.vtp`` (:mod:`silowf.export.vtp`);
- ``h5md`` (not by default): ``particles.h5md``, H5MD 1.1 (:mod:`silowf.export.h5md`).

Fields of every ``silowf fields`` HDF5 file found (whatever the format): ``<stem>.pvd`` of
``<stem>/<snapshot>.vti`` image data, (r, z) grids on the x = r, z = z plane with in-plane vectors
(:mod:`silowf.export.fields`). The ``-o`` folder rules are in :mod:`silowf.export.outdir`.

Dumps that silowf did not write are read into a temporary ``trajectory.h5`` first (``silowf export DUMP…``,
:func:`silowf.export.exporter.export`), then exported the same way.
"""

from __future__ import annotations

__all__ = ["DEFAULT_FORMATS", "ExportFormat", "ExportResult", "export"]
_HOME = {"DEFAULT_FORMATS": "formats", "ExportFormat": "formats", "ExportResult": "exporter", "export": "exporter"}


def __getattr__(name: str):
    """The public names, imported on first use (so that building the CLI's parser does not load h5py or cg)."""
    if name not in _HOME:
        raise AttributeError(f"module 'silowf.export' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(f"silowf.export.{_HOME[name]}"), name)
