"""The HDF5 trajectory (``docs/formats.md``): the names of :mod:`silowf.io.h5write` (dumps -> HDF5)
and :mod:`silowf.io.h5read` (HDF5 -> arrays), importable from here as before the split."""

from silowf.io.h5read import FORMAT, FORMAT_VERSION, Trajectory, check_trajectory, open_trajectory, read_trajectory
from silowf.io.h5write import convert_dumps, convert_run

__all__ = ["FORMAT", "FORMAT_VERSION", "Trajectory", "check_trajectory", "convert_dumps", "convert_run",
           "open_trajectory", "read_trajectory"]
