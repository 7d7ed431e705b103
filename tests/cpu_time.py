"""Where the test suite's time goes (a developer tool, opt-in): ``pytest --cpu-report=FILE`` writes FILE, a CSV
with one row per test — its wall time in s, the CPU s of the test process (``time.process_time``: every thread,
so an in-process engine's OpenMP threads too) and of the child processes that finished during it
(``getrusage(RUSAGE_CHILDREN)``: the engines run as children), its markers, file and outcome. Setup and
teardown count with the test (a module-scoped run is charged to the first test that uses it). With pytest-xdist
each worker measures its own tests and the rows travel to the controller in the reports, so one FILE comes out
(written row by row: an interrupted run still tells);
the terminal summary adds the CPU of the whole run (every worker, its start-up and collection included), which
is what 2 idle cores have to get through."""

from __future__ import annotations

import csv
import os
import resource
import time
from pathlib import Path

import pytest

FIELDS = ("nodeid", "file", "markers", "outcome", "worker", "wall_s", "cpu_self_s", "cpu_children_s",
          "cpu_total_s")
# pytest's own marks and the grouping marks of conftest.py, not what a test is
_NOT_MARKERS = {"parametrize", "usefixtures", "filterwarnings", "xdist_group"}


def _children_cpu_s() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _all_cpu_s() -> float:
    """CPU s of this process and of all its finished (waited-for) children."""
    return time.process_time() + _children_cpu_s()


class CpuReport:
    """The plugin: measures on the process that runs a test, collects and writes where the reports arrive."""

    def __init__(self, path: Path, is_worker: bool):
        self.path = path
        self.is_worker = is_worker
        self.rows: list[dict] = []
        self._writer = None
        if not is_worker:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._file = path.open("w", newline="", buffering=1)
            self._writer = csv.DictWriter(self._file, fieldnames=FIELDS)
            self._writer.writeheader()
        self._start: dict[str, tuple[float, float, float]] = {}
        self._outcome: dict[str, str] = {}

    @pytest.hookimpl(hookwrapper=True, tryfirst=True)
    def pytest_runtest_protocol(self, item, nextitem):
        self._start[item.nodeid] = (time.perf_counter(), time.process_time(), _children_cpu_s())
        yield

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_makereport(self, item, call):
        outcome = yield
        report = outcome.get_result()
        if report.outcome != "passed" or call.when == "call":
            self._outcome.setdefault(item.nodeid, report.outcome)
        if call.when != "teardown" or item.nodeid not in self._start:
            return
        wall0, self0, children0 = self._start.pop(item.nodeid)
        cpu_self = time.process_time() - self0
        cpu_children = _children_cpu_s() - children0
        report.cpu_time = {
            "file": os.path.relpath(item.path, item.config.rootpath),
            "markers": " ".join(sorted({m.name for m in item.iter_markers()} - _NOT_MARKERS)),
            "outcome": self._outcome.pop(item.nodeid, "passed"),
            "worker": os.environ.get("PYTEST_XDIST_WORKER", "main"),
            "wall_s": round(time.perf_counter() - wall0, 3),
            "cpu_self_s": round(cpu_self, 3),
            "cpu_children_s": round(cpu_children, 3),
            "cpu_total_s": round(cpu_self + cpu_children, 3),
        }

    def pytest_runtest_logreport(self, report):
        row = getattr(report, "cpu_time", None)
        if row is not None and self._writer is not None:
            self.rows.append({"nodeid": report.nodeid, **row})
            self._writer.writerow(self.rows[-1])

    def pytest_terminal_summary(self, terminalreporter):
        if self._writer is None:
            return
        self._file.close()
        rows = sorted(self.rows, key=lambda r: -r["cpu_total_s"])
        total = sum(r["cpu_total_s"] for r in rows)
        children = sum(r["cpu_children_s"] for r in rows)
        write = terminalreporter.write_line
        write(f"cpu-report: {len(rows)} tests, {total:.1f} CPU-s in the tests ({children:.1f} s of it in child "
              f"processes); the whole run so far {_all_cpu_s():.1f} CPU-s (workers included once they have "
              f"exited); rows in {self.path}")
        for r in rows[:15]:
            write(f"  {r['cpu_total_s']:8.1f} CPU-s {r['wall_s']:8.1f} s wall  {r['nodeid']}  [{r['markers']}]")


def pytest_addoption(parser):
    parser.addoption("--cpu-report", metavar="FILE", default=None,
                     help="write the wall and CPU seconds of every test (own + child processes) to FILE (CSV)")


def pytest_configure(config):
    path = config.getoption("--cpu-report")
    if path:
        config.pluginmanager.register(CpuReport(Path(path).resolve(), hasattr(config, "workerinput")),
                                      "cpu_report")
