"""Shared fixtures: paths of the shipped scenes, a LIGGGHTS marker that skips only if the binary is absent."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCENES = ROOT / "campaigns" / "scenes"


_RELIABILITY = {"bad_input": [0, 0], "fault": [0, 0]}


def pytest_runtest_logreport(report):
    if report.when != "call":
        return
    for marker in _RELIABILITY:
        if marker in report.keywords:
            _RELIABILITY[marker][0] += 1
            _RELIABILITY[marker][1] += report.passed


def pytest_terminal_summary(terminalreporter):
    """The dashboard numbers of issue #9: bad inputs tried and refused, faults injected and survived."""
    b, f = _RELIABILITY["bad_input"], _RELIABILITY["fault"]
    if b[0] or f[0]:
        terminalreporter.write_line(f"reliability: {b[1]}/{b[0]} bad inputs refused cleanly, "
                                    f"{f[1]}/{f[0]} injected faults survived with nothing lost")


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
