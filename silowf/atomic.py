"""Atomic file writes: write to a temporary file beside the target, fsync, then rename over it.

A reader therefore sees either the old complete file or the new complete file, never a partial one.
On a full disk the temporary file cannot be written; :func:`overwrite_in_place` then rewrites a file
within the bytes it already has (written with ``reserve_bytes``), and :func:`naming` makes an OSError
raised while writing name the file.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Iterator


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path in the target's directory; on success it replaces ``path``.

    An OSError that names no file (a failed write, e.g. a full disk) is raised naming ``path``."""
    path = Path(path)
    with naming(path):
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        os.close(fd)
        tmp_path = Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_path, 0o666 & ~umask)  # mkstemp makes 0600; results are meant to be shared
        try:
            yield tmp_path
            with open(tmp_path, "rb+") as f:
                os.fsync(f.fileno())
            os.replace(tmp_path, path)
        finally:
            if tmp_path.exists():
                tmp_path.unlink()


#: errno values of a full disk or quota: when :func:`rewrite_json` falls back to writing in place.
NO_SPACE = (errno.ENOSPC, errno.EDQUOT)


def write_text(path: str | Path, text: str, reserve_bytes: int = 0) -> None:
    """Write ``text`` atomically; pad it with spaces before its last line break to ``reserve_bytes``."""
    with atomic_path(path) as tmp:
        tmp.write_text(_padded(text, reserve_bytes), encoding="utf-8")


def _padded(text: str, size: int) -> str:
    """``text`` with spaces before its final line break so that it takes ``size`` bytes (UTF-8)."""
    missing = size - len(text.encode("utf-8"))
    if missing <= 0:
        return text
    body, end = (text[:-1], "\n") if text.endswith("\n") else (text, "")
    return body + " " * missing + end


def _json_text(data: Any) -> str:
    return json.dumps(data, indent=1, sort_keys=False, allow_nan=False) + "\n"


def write_json(path: str | Path, data: Any, reserve_bytes: int = 0) -> None:
    """Write ``data`` as JSON atomically (padded to ``reserve_bytes`` with white space JSON ignores)."""
    write_text(path, _json_text(data), reserve_bytes)


def rewrite_json(path: str | Path, data: Any) -> None:
    """Replace the JSON file ``path`` atomically; on a full disk, overwrite it in place instead."""
    try:
        write_json(path, data)
    except OSError as e:
        if e.errno not in NO_SPACE or not Path(path).is_file():
            raise
        overwrite_in_place(path, _json_text(data))


def overwrite_in_place(path: str | Path, text: str) -> None:
    """Rewrite the existing ``path`` with ``text`` (padded to the file's size) without allocating space.

    For a full disk only: not atomic (a crash during the write leaves a partial file). OSError (ENOSPC)
    if ``text`` is longer than the file.
    """
    path = Path(path)
    with open(path, "r+b") as f:
        size = os.fstat(f.fileno()).st_size
        data = _padded(text, size).encode("utf-8")
        if len(data) > size:
            raise OSError(errno.ENOSPC, f"No space left on device (and {len(data)} bytes do not fit in place)",
                          str(path))
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


@contextlib.contextmanager
def naming(path: str | Path) -> Iterator[None]:
    """Re-raise an OSError that names no file (a failed write to an open file) as one naming ``path``."""
    try:
        yield
    except OSError as e:
        if e.filename is not None or e.errno is None:
            raise
        raise OSError(e.errno, e.strerror or str(e), str(path)) from e
