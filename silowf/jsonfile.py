"""Reading the JSON files of a run directory (``summary.json``, ``scene.resolved.json``): one JSON object per
file, every refusal an :class:`~silowf.errors.InputError` (exit status 2) naming the file."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from .errors import InputError


def read_object(path: str | os.PathLike[str], what: str, missing: str) -> dict[str, Any]:
    """The JSON object in ``path``; ``what`` says what the file holds ("a run summary"), ``missing`` what the
    message of an absent file adds in parentheses (where the file comes from). InputError if the file is
    absent, not readable JSON or not an object."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: no such file ({missing})") from None
    except (OSError, ValueError) as e:
        reason = getattr(e, "strerror", None) or e
        raise InputError(f"{path}: not a readable JSON file, {what} expected ({reason})") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: not {what} (expected a JSON object, found {type(data).__name__})")
    return data


def read_object_if_present(path: str | os.PathLike[str], what: str) -> dict[str, Any] | None:
    """:func:`read_object`, or None if there is no file at ``path`` (not even a dangling link)."""
    return read_object(path, what, "") if os.path.lexists(path) else None


def _name(key: str, where: str) -> str:
    return f"{where}.{key}" if where else key


def section(data: dict[str, Any], key: str, path: str | os.PathLike[str], where: str = "") -> dict[str, Any]:
    """``data[key]``, an object ({} if absent); InputError naming the file and the key if it is not one."""
    sec = data.get(key, {})
    if not isinstance(sec, dict):
        raise InputError(f"{path}: '{_name(key, where)}' must be an object, found {json.dumps(sec)[:40]}")
    return sec


def number(data: dict[str, Any], key: str, path: str | os.PathLike[str], where: str = "") -> float | None:
    """``data[key]`` as a float, None if absent or null; InputError naming the file and the field if it is not a
    number (a boolean is not one)."""
    v = data.get(key)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InputError(f"{path}: {_name(key, where)} = {json.dumps(v)[:40]}, expected a number")
    return float(v)


def text(data: dict[str, Any], key: str, path: str | os.PathLike[str], where: str = "") -> str | None:
    """``data[key]``, a string, None if absent or null; InputError naming the file and the field otherwise."""
    v = data.get(key)
    if v is None or isinstance(v, str):
        return v
    raise InputError(f"{path}: {_name(key, where)} = {json.dumps(v)[:40]}, expected a string")
