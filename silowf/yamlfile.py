"""Safe reading of silowf's YAML files (scenes, campaigns): bounded size, no aliases, limited depth, no
duplicate keys, regular files only; every refusal an :class:`InputError` naming the file."""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

import yaml

from .errors import InputError

MAX_FILE_BYTES = 1 << 20     # a scene or campaign file (1 MiB)
MAX_YAML_DEPTH = 64          # nesting levels of a scene or campaign file


class _Refused(yaml.YAMLError):
    """A YAML construct silowf files may not use; the message is the whole explanation."""


class _Loader(yaml.SafeLoader):
    """The safe loader, refusing aliases (billion-laughs bombs), nesting deeper than MAX_YAML_DEPTH (the
    composer recurses per level) and a key given twice in one mapping (YAML would keep the last silently)."""

    def __init__(self, stream: str):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        mark = self.peek_event().start_mark
        if self.check_event(yaml.AliasEvent):
            raise _Refused(f"YAML aliases (*name) are not allowed in silowf files (line {mark.line + 1})")
        if self._depth >= MAX_YAML_DEPTH:
            raise _Refused(f"nested deeper than {MAX_YAML_DEPTH} levels (line {mark.line + 1}, column "
                           f"{mark.column + 1})")
        self._depth += 1
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            if not isinstance(key_node, yaml.ScalarNode) or key_node.tag == "tag:yaml.org,2002:merge":
                continue  # unhashable keys: the safe constructor's own error
            key = self.construct_object(key_node)
            if key in seen:
                raise _Refused(f"key {key!r} is given twice in one mapping (line {key_node.start_mark.line + 1}); "
                               "give each key once")
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _read_bounded(p: Path) -> bytes:
    """The bytes of the regular file ``p``, at most MAX_FILE_BYTES; InputError for anything else.

    Opened non-blocking, so a FIFO is refused instead of waiting for a writer; devices (``/dev/zero``) and
    directories are refused before a byte is read."""
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY)
    except OSError as e:
        raise InputError(f"{p}: cannot read ({e.strerror})") from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            kind = ("a directory" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode) else
                    "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "not a plain file")
            raise InputError(f"{p}: not a regular file ({kind}); give a YAML file")
        chunks, size = [], 0
        while size <= MAX_FILE_BYTES:
            chunk = os.read(fd, MAX_FILE_BYTES + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as e:
        raise InputError(f"{p}: cannot read ({e.strerror})") from None
    finally:
        os.close(fd)
    if size > MAX_FILE_BYTES:
        raise InputError(f"{p}: larger than {MAX_FILE_BYTES} bytes ({MAX_FILE_BYTES / 2 ** 20:g} MiB), the limit "
                         "for silowf files")
    return b"".join(chunks)


def load_yaml_mapping(path: str | Path) -> Any:
    """Read a scene or campaign YAML file safely (no tags, no code; size, depth, aliases and duplicate keys
    limited: see :class:`_Loader` and :func:`_read_bounded`); errors name the file."""
    p = Path(path)
    raw = _read_bounded(p)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise InputError(f"{p}: not UTF-8 text (byte {e.start})") from None
    if not text.strip():
        raise InputError(f"{p}: the file is empty")
    loader = _Loader(text)
    try:
        data = loader.get_single_data()
    except _Refused as e:
        raise InputError(f"{p}: {e}") from None
    except yaml.YAMLError as e:
        raise InputError(f"{p}: invalid YAML: {' '.join(str(e).split())}") from None
    finally:
        loader.dispose()
    if data is None:
        raise InputError(f"{p}: the file is empty (no YAML content)")
    return data
