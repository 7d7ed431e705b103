"""Shared fixtures: paths of the shipped scenes, a LIGGGHTS marker that skips only if the engine's own
discovery (``$SILOWF_LIGGGHTS``, else ``liggghts`` on PATH) finds no binary."""

from __future__ import annotations

from pathlib import Path

import pytest

import cpu_time

ROOT = Path(__file__).resolve().parent.parent
SCENES = ROOT / "campaigns" / "scenes"


def pytest_addoption(parser):
    """``--cpu-report=FILE``: wall and CPU s of every test, its own and its engines' (tests/cpu_time.py), to
    find what makes the suite slow: ``pytest -n 2 --dist loadgroup -m "not slow and not engine and not mpi"
    --cpu-report=/tmp/fast.csv tests``; the CPU total, not the wall time, says what 2 idle cores take."""
    cpu_time.pytest_addoption(parser)


def pytest_configure(config):
    cpu_time.pytest_configure(config)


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
    from silowf.engines.liggghts.runtime import find_binary
    from silowf.errors import EngineNotAvailable

    try:
        find_binary()
    except EngineNotAvailable as e:
        return str(e)
    return None


def _shared_runs(item: pytest.Item) -> list[str]:
    """The module- and session-scoped fixtures of this project that ``item`` uses (each an engine run or a
    built data set made once per worker), named with their module (module scope) and parameter index (no
    ``]`` or ``@``: xdist reads the group after the nodeid's last ``@`` only when no ``]`` follows it)."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return []
    params = getattr(getattr(item, "callspec", None), "indices", {})
    names = []
    for name in info.names_closure:
        defs = info.name2fixturedefs.get(name)
        if not defs or not defs[-1].baseid or defs[-1].scope not in ("module", "session"):
            continue  # pytest's own (tmp_path_factory: baseid "") and function/class scope
        where = item.module.__name__ + "." if defs[-1].scope == "module" else ""
        names.append(f"{where}{name}" + (f"#{params[name]}" if name in params else ""))
    return names


def _group_shared_runs(items: list[pytest.Item]) -> None:
    """For ``--dist loadgroup`` (make test): tests sharing a module- or session-scoped run go to one worker
    (that run is made once), every other test to whichever worker is free; the files holding a slow or engine
    test are put first (stably, so each file's tests stay together), so the long ones start early instead of
    leaving one worker busy at the end."""
    for item in items:
        for name in _shared_runs(item):
            item.add_marker(pytest.mark.xdist_group(name))
    heavy = {item.path for item in items if "slow" in item.keywords or "engine" in item.keywords}
    items.sort(key=lambda item: item.path not in heavy)


def pytest_collection_modifyitems(config, items):
    _group_shared_runs(items)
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
