"""Superquadric tests: ``sq_binary`` skips (with the reason) only when the superquadric build is absent."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))  # sqhelpers (this directory has no __init__.py)

from silowf.engines.liggghts import runtime as liggghts  # noqa: E402

SKIP_REASON = (f"superquadric LIGGGHTS not built: run '{liggghts.BUILD_COMMAND}' (or set "
               f"{liggghts.SUPERQUADRIC_ENV})")


@pytest.fixture(scope="session")
def sq_binary() -> str:
    b = liggghts.superquadric_binary()
    if b is None:
        pytest.skip(SKIP_REASON)
    if not liggghts.info(b).has_superquadric:
        pytest.fail(f"{b} is registered as the superquadric build but lacks atom_style superquadric")
    return b
