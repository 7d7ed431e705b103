"""Campaign test helpers (a module name of its own: several test folders have a conftest.py)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from silowf.campaign import CampaignOptions, RunnerRef

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
FAKE = "fakerun:run_one"  # the fake runner, as ``--runner`` takes it
#: run_campaign's options for the fake runner (importable by the workers from this folder), no progress line
FAKE_OPTIONS = CampaignOptions(runner=RunnerRef.from_arg(FAKE), extra_path=(str(HERE),), progress=False)

BASE_SCENE = """\
name: tiny
engine: liggghts
seed: 1001
silo: {diameter: 9 d*, orifice_diameter: 5 d*}
grains: {shape: sphere, diameter: 2.4 mm, count: 100}
contact: {stiffness_factor: 2.0e4}
"""

#: A campaign of spheres and rods (L/d = 3) in a 12 d* silo, one case each; a test adds its grid and repeats.
SPHERES_AND_RODS = """\
base: scenes/tiny.yaml
set: {silo.diameter: 12 d*}
zip:
  grains.shape: [sphere, rod]
  grains.aspect_ratio: [1, 3]
  grains.spheres_per_rod: [1, 3]
"""

#: Four orifice sizes, one run each; a test adds its repeats.
FOUR_ORIFICES = """\
base: scenes/tiny.yaml
grid:
  silo.orifice_diameter: ["4.5 d*", "5 d*", "5.5 d*", "6 d*"]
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


def refuse_campaign(text: str, fragment: str, camp_dir: Path, tmp_path: Path, capsys, *flags: str) -> str:
    """Write ``text`` as the campaign file CAMP_DIR/c.yaml and check that ``campaign run FILE -o OUT FLAGS…``
    refuses it (:func:`refusal.assert_refused`: exit 2, one message with ``fragment``, nothing written under
    ``tmp_path``) naming the file; returns the message."""
    from refusal import assert_refused

    f = camp_dir / "c.yaml"
    f.write_text(text)
    msg = assert_refused(["campaign", "run", f, "-o", tmp_path / "out", *flags], fragment, capsys, watch=[tmp_path])
    assert f"{f}: " in msg
    return msg


def alive(pid: int) -> bool:
    """True while process ``pid`` runs (a zombie is dead for our purpose)."""
    try:
        os.kill(pid, 0)
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except (ProcessLookupError, OSError):
        return False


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
