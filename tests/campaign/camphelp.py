"""Campaign test helpers (a module name of its own: several test folders have a conftest.py)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
FAKE = "fakerun:run_one"

BASE_SCENE = """\
name: tiny
engine: liggghts
seed: 1001
silo: {diameter: 9 d*, orifice_diameter: 5 d*}
grains: {shape: sphere, diameter: 2.4 mm, count: 100}
contact: {stiffness_factor: 2.0e4}
"""


def cli_env(**extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), str(ROOT)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env.update(extra)
    return env


CLI = [sys.executable, "-c", "import sys; from silowf.cli import main; sys.exit(main())"]


def run_cli(args: list[str], env: dict[str, str] | None = None, timeout: float = 120,
            **kw) -> subprocess.CompletedProcess:
    return subprocess.run(CLI + [str(a) for a in args], env=env or cli_env(), capture_output=True, text=True,
                          timeout=timeout, **kw)


def start_cli(args: list[str], env: dict[str, str] | None = None, **kw) -> subprocess.Popen:
    return subprocess.Popen(CLI + [str(a) for a in args], env=env or cli_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def read_log(path: Path) -> list[tuple[str, str, int]]:
    if not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines():
        ev, h, pid = line.split()
        out.append((ev, h, int(pid)))
    return out


def fill_runs(campaign, out: Path, skip_errors: bool = True) -> None:
    """Write every run of ``campaign`` in-process with the fake runner (no workers: for report/summary tests)."""
    import fakerun
    from silowf.campaign.store import Store
    from silowf.errors import SilowfError

    store = Store(out)
    store.write_plan(campaign, {})
    for r in campaign.runs:
        try:
            fakerun.run_one(r.scene, store.run_dir(r.run_id), overwrite=True)
        except SilowfError:
            if not skip_errors:
                raise
