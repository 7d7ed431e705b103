"""The Jinja environment every engine's input is rendered with (``templates/``, shipped through
:mod:`silowf.resources`): strict about undefined names, no escaping, and only finite numbers, bools and
strings silowf built itself reach an input (LIGGGHTS has a ``shell`` command; scene strings never reach it)."""

from __future__ import annotations

import math
from typing import Any

import jinja2

from ..resources import templates_dir


def environment() -> jinja2.Environment:
    """A Jinja environment over :func:`silowf.resources.templates_dir` (``liggghts/…``, ``lammps/…``)."""
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(templates_dir())),
                             undefined=jinja2.StrictUndefined, autoescape=False,
                             keep_trailing_newline=True)
    env.finalize = _finalize
    return env


def _finalize(value: Any) -> Any:
    """Every value that reaches a deck is a number, a bool or a string we built ourselves."""
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"non-finite number {value!r} would reach the deck")
        return repr(value)
    return value
