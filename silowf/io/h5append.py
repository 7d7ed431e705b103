"""Buffered, chunked, compressed appends to an HDF5 dataset (the writer's storage policy)."""

from __future__ import annotations

import h5py
import numpy as np

__all__ = ["GZIP_LEVEL", "Appender"]

GZIP_LEVEL = 4


class Appender:
    """Buffered appends to a resizable, chunked, compressed dataset (one write per chunk).

    ``nan_policy`` (float frame datasets): a chunk that is all NaN (every grain absent) is not
    written at all (it reads back as the NaN fill value); a chunk with less than
    ``NAN_COMPRESS_FRACTION`` NaN is stored with the compression filter skipped for that chunk
    (``write_direct_chunk`` with filter mask 1, what HDF5 itself does when a filter cannot shrink
    a chunk): DEM floats are noise to a compressor (deflate/lzf save < 10 % on them) while
    decompressing costs several times the read; chunks dominated by absent grains are
    compressed.  Every reader decodes such chunks transparently."""

    NAN_COMPRESS_FRACTION = 0.75

    def __init__(self, group: h5py.Group, name: str, shape_tail: tuple, dtype, chunk_rows: int,
                 compression, unit: str, fill=None, nan_policy: bool = False):
        kw = {}
        if compression == "lzf":  # not decodable by h5dump/MATLAB/Julia/ParaView: write gzip instead
            compression = "gzip"
        if compression == "gzip":
            # per-grain float frames (NaN policy, raw chunks written with filter mask 1 = deflate
            # skipped): deflate alone, level 1; every other dataset: shuffle + deflate level 4
            if nan_policy and np.dtype(dtype).kind == "f":
                kw["compression_opts"] = 1
            else:
                kw["compression_opts"] = GZIP_LEVEL
                kw["shuffle"] = True
        self.ds = group.create_dataset(
            name, shape=(0,) + shape_tail, maxshape=(None,) + shape_tail, dtype=dtype,
            chunks=(max(1, chunk_rows),) + shape_tail, compression=compression,
            fillvalue=fill, **kw,
        )
        self.ds.attrs["unit"] = unit
        self.chunk = max(1, chunk_rows)
        self.tail = shape_tail
        self.dtype = np.dtype(dtype)
        self.nan_policy = bool(nan_policy and compression is not None and self.dtype.kind == "f")
        if self.nan_policy:
            self.ds.attrs["chunk_storage"] = (
                "all-NaN chunks not stored (read as the NaN fill value); chunks with less than "
                f"{self.NAN_COMPRESS_FRACTION:.0%} NaN stored with the filter skipped"
            )
        self.buf: list[np.ndarray] = []
        self.nbuf = 0
        self.n = 0

    def append(self, arr: np.ndarray) -> None:
        if arr.shape[0] == 0:
            return
        self.buf.append(arr)
        self.nbuf += arr.shape[0]
        if self.nbuf >= self.chunk:
            self.flush()

    def flush(self) -> None:
        if not self.buf:
            return
        block = np.concatenate(self.buf) if len(self.buf) > 1 else self.buf[0]
        self.buf, self.nbuf = [], 0
        n0 = self.n
        self.n += block.shape[0]
        self.ds.resize(self.n, axis=0)
        if not self.nan_policy:
            self.ds[n0:self.n] = block
            return
        # chunk-aligned blocks (appends are flushed at chunk boundaries)
        for c0 in range(0, block.shape[0], self.chunk):
            part = block[c0:c0 + self.chunk]
            start = n0 + c0
            nan = np.isnan(part)
            frac = float(nan.mean()) if nan.size else 1.0
            if frac == 1.0:
                continue
            if frac >= self.NAN_COMPRESS_FRACTION or start % self.chunk:
                self.ds[start:start + part.shape[0]] = part
                continue
            if part.shape[0] < self.chunk:
                full = np.full((self.chunk,) + self.tail, np.nan, dtype=self.dtype)
                full[: part.shape[0]] = part
                part = full
            self.ds.id.write_direct_chunk(
                (start,) + (0,) * len(self.tail),
                np.ascontiguousarray(part, dtype=self.dtype).tobytes(), filter_mask=1,
            )
