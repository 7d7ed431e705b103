"""Shared fixtures: paths of the shipped scenes, a LIGGGHTS marker that skips only if the binary is absent."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCENES = ROOT / "campaigns" / "scenes"


def pytest_collection_modifyitems(config, items):
    if shutil.which("liggghts"):
        return
    skip = pytest.mark.skip(reason="LIGGGHTS binary not installed (apt-get install liggghts)")
    for item in items:
        if "engine" in item.keywords:
            item.add_marker(skip)


@pytest.fixture
def scene_path():
    def get(name: str) -> Path:
        return SCENES / f"{name}.yaml"
    return get
