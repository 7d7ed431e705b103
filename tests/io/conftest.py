"""Fixtures of the dump and trajectory tests (the dump writers are in dumphelp.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from dumphelp import ATOM_NAMES, DATA, dump_text


@pytest.fixture
def write_dump(tmp_path):
    def _write(name, frames, names=ATOM_NAMES, **kw) -> Path:
        p = tmp_path / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(dump_text(frames, names, **kw))
        return p

    return _write


@pytest.fixture
def sample_run(tmp_path):
    """A copy of a trimmed real LIGGGHTS run directory (``rods`` or ``spheres``)."""
    import shutil

    def _copy(kind: str) -> Path:
        dst = tmp_path / kind
        shutil.copytree(DATA / kind, dst)
        return dst

    return _copy
