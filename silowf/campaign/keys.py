"""Dotted scene keys (``silo.orifice_diameter``): checked against the scene model, set and read in a
scene mapping, and the normalised values that ``where``/``exclude`` match. Campaigns, the accuracy study and
``silowf validate`` apply overrides through these functions (one semantics: ``null`` removes a key, a
mapping merges)."""

from __future__ import annotations

import copy
import difflib
from typing import Any

from pydantic import BaseModel

from ..errors import InputError
from ..scene import LengthSpec, Scene


def _sub_model(model: type[BaseModel], name: str) -> type[BaseModel] | None:
    f = model.model_fields[name]
    ann = f.annotation
    cands = [ann] + list(getattr(ann, "__args__", ()))
    for a in cands:
        if isinstance(a, type) and issubclass(a, BaseModel) and a is not LengthSpec:
            return a
    return None


def _all_paths(model: type[BaseModel] = Scene, prefix: str = "") -> list[str]:
    out = []
    for name in model.model_fields:
        p = f"{prefix}{name}"
        out.append(p)
        sub = _sub_model(model, name)
        if sub is not None:
            out.extend(_all_paths(sub, p + "."))
    return out


SCENE_KEYS = tuple(_all_paths())


def check_key(key: Any, where: str) -> tuple[str, ...]:
    """The path of a dotted scene key; InputError naming it (with a suggestion) if it is not a scene field."""
    if not isinstance(key, str) or not key:
        raise InputError(f"{where}: keys must be dotted scene paths like 'silo.orifice_diameter' (got {key!r})")
    parts = tuple(key.split("."))
    model: type[BaseModel] | None = Scene
    for i, part in enumerate(parts):
        if model is None or part not in model.model_fields:
            close = difflib.get_close_matches(key, SCENE_KEYS, n=1, cutoff=0.6)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            if model is None:
                msg = f"'{'.'.join(parts[:i])}' has no sub-keys"
            else:
                allowed = ", ".join(model.model_fields)
                msg = f"'{part}' is not a field of {'.'.join(parts[:i]) or 'the scene'} (allowed: {allowed})"
            raise InputError(f"{where}: unknown scene key '{key}': {msg}{hint}")
        model = _sub_model(model, part)
    if key == "name":
        raise InputError(f"{where}: 'name' is set by the campaign (scene names are not part of a run's identity)")
    return parts


def set_path(data: dict[str, Any], parts: tuple[str, ...], value: Any) -> None:
    node = data
    for part in parts[:-1]:
        nxt = node.get(part)
        if not isinstance(nxt, dict):
            nxt = {}
            node[part] = nxt
        node = nxt
    last = parts[-1]
    if value is None:
        node.pop(last, None)
    elif isinstance(value, dict) and isinstance(node.get(last), dict):
        for k, v in value.items():
            set_path(node[last], (str(k),), v)
    else:
        node[last] = copy.deepcopy(value)


def get_path(data: Any, parts: tuple[str, ...]) -> Any:
    node = data
    for part in parts:
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def norm(v: Any) -> Any:
    """Value used for matching ``where``/``exclude``: numbers as float, strings without extra spaces."""
    if isinstance(v, bool):
        return v
    if isinstance(v, (int, float)):
        return float(v)
    if isinstance(v, str):
        return " ".join(v.split())
    if isinstance(v, list):
        return tuple(norm(x) for x in v)
    if isinstance(v, dict):
        return tuple(sorted((k, norm(x)) for k, x in v.items()))
    return v


def fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, list):
        return "[" + ",".join(fmt(x) for x in v) + "]"
    return str(v)
