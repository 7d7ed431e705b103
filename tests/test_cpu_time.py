"""``--cpu-report=FILE`` (tests/cpu_time.py): the CPU a test spends itself and in its finished child processes
land in their own columns, with the test's markers, in one CSV."""

from __future__ import annotations

import csv
from pathlib import Path

pytest_plugins = ["pytester"]

BURN = "import time\nt = time.process_time()\nwhile time.process_time() - t < 0.3:\n    pass\n"


def test_own_and_child_cpu_are_counted_apart(pytester, monkeypatch):
    pytester.makepyfile(test_burn=f"""
import subprocess, sys, time
import pytest

def test_self():
{"".join("    " + line + chr(10) for line in BURN.splitlines())}
@pytest.mark.slow
def test_child():
    subprocess.run([sys.executable, "-c", {BURN!r}], check=True)
""")
    report = pytester.path / "cpu.csv"
    monkeypatch.setenv("PYTHONPATH", str(Path(__file__).resolve().parent))  # where cpu_time.py is
    result = pytester.runpytest_subprocess("-p", "cpu_time", f"--cpu-report={report}", "-p", "no:cacheprovider",
                                           "-W", "ignore::pytest.PytestUnknownMarkWarning")
    result.assert_outcomes(passed=2)
    result.stdout.fnmatch_lines(["cpu-report: 2 tests, * CPU-s in the tests*"])
    rows = {r["nodeid"].split("::")[-1]: r for r in csv.DictReader(report.open())}
    own, child = rows["test_self"], rows["test_child"]
    assert float(own["cpu_self_s"]) >= 0.3 and float(own["cpu_children_s"]) < 0.1
    assert float(child["cpu_children_s"]) >= 0.3 and float(child["cpu_self_s"]) < 0.3
    assert abs(float(child["cpu_total_s"]) - float(child["cpu_self_s"]) - float(child["cpu_children_s"])) < 2e-3
    assert child["markers"] == "slow" and own["markers"] == "" and own["outcome"] == "passed"
    assert own["file"] == "test_burn.py"
