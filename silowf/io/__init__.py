"""Engine dump parsing and the HDF5 trajectory format (see ``docs/formats.md``)."""

from silowf.io.dumps import (
    DumpFrame,
    DumpReader,
    TruncatedFrameWarning,
    iter_dump_frames,
    read_timeseries,
)

__all__ = [
    "DumpFrame",
    "DumpReader",
    "TruncatedFrameWarning",
    "iter_dump_frames",
    "read_timeseries",
]

from silowf.io.trajectory import (  # noqa: E402
    FORMAT,
    FORMAT_VERSION,
    Trajectory,
    check_trajectory,
    convert_dumps,
    convert_run,
    open_trajectory,
    read_trajectory,
)

__all__ += ["FORMAT", "FORMAT_VERSION", "Trajectory", "check_trajectory", "convert_dumps", "convert_run",
            "open_trajectory", "read_trajectory"]

from silowf.io.foreign import DumpOptions  # noqa: E402

__all__ += ["DumpOptions"]
