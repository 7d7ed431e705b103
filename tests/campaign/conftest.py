"""Campaign test fixtures: a tiny base scene and campaign files in tmp_path (helpers: camphelp.py)."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from camphelp import BASE_SCENE


@pytest.fixture
def camp_dir(tmp_path: Path) -> Path:
    d = tmp_path / "camp"
    (d / "scenes").mkdir(parents=True)
    (d / "scenes" / "tiny.yaml").write_text(BASE_SCENE)
    return d


@pytest.fixture
def write_campaign(camp_dir: Path):
    def write(text: str, name: str = "c.yaml") -> Path:
        p = camp_dir / name
        p.write_text(textwrap.dedent(text))
        return p
    return write
