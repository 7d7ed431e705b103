"""Shared fixtures: paths of the shipped scenes, a LIGGGHTS marker that skips only if the engine's own
discovery (``$SILOWF_LIGGGHTS``, else ``liggghts`` on PATH) finds no binary."""

from __future__ import annotations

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


def _liggghts_missing() -> str | None:
    """Why the engine tests cannot run, as the engine's own discovery says; None if LIGGGHTS is found."""
    from silowf.engines.liggghts import find_binary
    from silowf.errors import EngineNotAvailable

    try:
        find_binary()
    except EngineNotAvailable as e:
        return str(e)
    return None


def pytest_collection_modifyitems(config, items):
    why = _liggghts_missing()
    if why is None:
        return
    skip = pytest.mark.skip(reason=why)
    for item in items:
        if "engine" in item.keywords:
            item.add_marker(skip)


@pytest.fixture
def scene_path():
    def get(name: str) -> Path:
        return SCENES / f"{name}.yaml"
    return get
