"""The particle formats of ``silowf export`` (a module of its own: the CLI imports it while building its parser,
without the exporters)."""

from __future__ import annotations

import enum


class ExportFormat(str, enum.Enum):
    """Particle output format: ``xdmf`` (XDMF 3 over an HDF5 file), ``vtp`` (a ``.pvd`` of ``.vtp`` files) or
    ``h5md`` (an H5MD 1.1 file).

    Units: all hold the same SI arrays (m, m/s, rad/s, kg; time values s).
    """

    XDMF = "xdmf"
    VTP = "vtp"
    H5MD = "h5md"


#: What ``silowf export`` writes without ``--format``: the two formats ParaView and OVITO open.
DEFAULT_FORMATS = (ExportFormat.XDMF, ExportFormat.VTP)
