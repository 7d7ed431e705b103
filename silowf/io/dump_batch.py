"""The regular frames of a dump, many per call into C++ (the ``native`` engine of :class:`~silowf.io.DumpReader`).

``silowf.io._rows.scan`` (``silowf/io/native/src/frames.cpp``) reads, from a byte offset of the mapped file,
the headers of consecutive frames in the engines' canonical form and parses their rows into one
column-major float64 array (at most :data:`BATCH_BYTES` of row text; frames over :data:`PART_BYTES` are
cut into parallel parts, smaller ones are spread over the threads).  Here the batch's columns are checked
and converted once (:func:`silowf.io.dump_frame.batch_columns`) and each frame's columns are views of
them.  The first frame that is not regular (another spelling, an unknown item, a bad or missing row, a
cut-short end) ends the batch; :meth:`DumpReader.frames` reads it with the general reader, which names any
error, then calls here again.  Values, dtypes and frame fields are those the general reader gives.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Generator

import numpy as np

from silowf.io.dump_frame import DumpFrame, batch_columns, column_names, finish_frame
from silowf.io.dump_rows import CPUS

if TYPE_CHECKING:  # pragma: no cover
    from silowf.io.dumps import DumpReader

__all__ = ["native_frames", "BATCH_BYTES", "PART_BYTES"]

#: row text per call (bounds the memory of one batch: about as many bytes of float64 columns); 0 reads every
#: frame with the general reader (the per-frame path: for comparisons, tests and benchmarks/parse_speed.py)
BATCH_BYTES = 8 << 20
#: a frame with more row text than this is parsed in parallel parts (when threads are allowed)
PART_BYTES = 1 << 20


def native_frames(reader: DumpReader, pos: int, index: int) -> Generator[DumpFrame, None, tuple[int, int]]:
    """Yield the regular frames from byte ``pos`` (frame ``index``) on; returns (offset, index) of the
    first frame not read (offset = the file's size when all were)."""
    from silowf.io import _rows

    threads = CPUS if reader.use_threads else 1
    while BATCH_BYTES > 0 and pos < reader.size:
        (stop, columns, units, box_cols, steps, counts, starts, times, boxes,
         cols) = _rows.scan(reader._mm, pos, BATCH_BYTES, threads, PART_BYTES)
        if not steps:
            break
        raw = columns.split()
        kind = "atoms" if raw[0] == "ATOMS" else "entries"
        names = column_names(raw[1:], reader.columns, f"{reader.path}: frame {index}")
        units = units.strip().lower() if units is not None else None
        box = np.array(boxes, dtype=np.float64).reshape(len(steps), 3, box_cols) if box_cols > 0 else None
        ints = batch_columns(kind, names, cols, counts, reader.validate)
        int_names = list(ints) if ints else []
        int_cols = np.stack([ints[k] for k in int_names]) if int_names else None
        r0 = 0
        for i, (step, n, start, time) in enumerate(zip(steps, counts, starts, times)):
            data = dict(zip(names, cols[:, r0:r0 + n]))  # each a contiguous view of the batch's column
            if int_cols is not None:
                data.update(zip(int_names, int_cols[:, r0:r0 + n]))
            fr = DumpFrame(reader.path, index, step, kind, n, list(names), data,
                           box=None if box is None else box[i], time=time, offset=start,
                           reader=reader, units=units)
            yield fr if ints is not None else finish_frame(fr, reader.validate)
            r0 += n
            index += 1
        pos = stop
    return pos, index
