"""``dumps/timeseries.txt`` (``fix print`` output with a ``# name name ...`` title line)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from silowf.errors import DumpFormatError

__all__ = ["read_timeseries"]


def read_timeseries(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read ``dumps/timeseries.txt`` (``fix print`` output with a ``# name name ...`` title line).

    Returns column name -> float64 array.  A partial last line (engine killed mid-write) is
    dropped; other malformed lines raise :class:`DumpFormatError`.
    """
    path = Path(path)
    try:
        text = path.read_bytes()
    except OSError as exc:
        raise DumpFormatError(f"{path}: cannot read time series: {exc.strerror}") from exc
    lines = text.splitlines()
    names = None
    rows = []
    partial_tail = not text.endswith(b"\n")
    for lineno, raw in enumerate(lines, 1):
        s = raw.strip()
        if not s:
            continue
        if s.startswith(b"#"):
            if names is None:
                names = s[1:].decode().split()
            continue
        parts = s.split()
        if names is None:
            raise DumpFormatError(f"{path}, line {lineno}: no '# name ...' title line before data")
        try:
            vals = [float(p) for p in parts]
            if len(vals) != len(names):
                raise ValueError
        except ValueError:
            if lineno == len(lines) and partial_tail:
                break
            raise DumpFormatError(
                f"{path}, line {lineno}: expected {len(names)} numbers, found "
                f"{s[:60].decode('utf-8', 'replace')!r}"
            ) from None
        rows.append(vals)
    if names is None:
        raise DumpFormatError(f"{path}: not a time series (no '# name ...' title line)")
    arr = np.array(rows, dtype=np.float64).reshape(-1, len(names))
    return {k: arr[:, i] for i, k in enumerate(names)}
