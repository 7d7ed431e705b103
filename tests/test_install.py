"""Installing silowf: scripts/setup.sh's checks (fast), and the wheel in a fresh venv (slow).

The slow test is issue #24's "done when": from a wheel in a fresh venv, in an empty folder, `silowf examples`,
`silowf render`, `silowf doctor` work, `engines build-liggghts` finds the shipped patches (and names them
as missing when they are gone), and the core venv is at most 500 MB (`du -sm`).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SETUP = ROOT / "scripts" / "setup.sh"
CORE_VENV_LIMIT_MB = 500


def _toolbox(tmp_path: Path, *tools: str) -> Path:
    """A PATH folder holding only ``tools`` (links to the real programs)."""
    box = tmp_path / "bin"
    box.mkdir()
    for t in ("bash", "dirname", "id", "grep", "head", "sort", *tools):
        real = shutil.which(t)
        if real is None:
            pytest.skip(f"{t} is not installed")
        (box / t).symlink_to(real)
    return box


def _setup_check(box: Path, tmp_path: Path, **env: str) -> subprocess.CompletedProcess:
    base = {"PATH": str(box), "HOME": str(tmp_path), "PYTHON": sys.executable, "VENV": str(tmp_path / "venv"),
            "SILOWF_APT": "no"}
    return subprocess.run([str(box / "bash"), str(SETUP), "--check"], env={**base, **env}, capture_output=True,
                          text=True, timeout=120)


def test_setup_names_each_missing_prerequisite_once_and_writes_nothing(tmp_path):
    box = _toolbox(tmp_path)                                   # no compiler, no make, no cmake, no LIGGGHTS
    p = _setup_check(box, tmp_path)
    assert p.returncode == 1
    err = p.stderr.splitlines()
    assert sum("C++17 compiler" in line for line in err) == 1 and sum("make nor ninja" in line for line in err) == 1
    assert "apt-get install --no-install-recommends g++ make" in p.stderr
    assert "CMake 3.18 or newer not on PATH: CMake from PyPI" in p.stdout   # not an error: pip provides it
    assert not (tmp_path / "venv").exists()


def test_setup_without_liggghts_is_a_note_not_a_failure(tmp_path):
    box = _toolbox(tmp_path, "g++", "make")
    p = _setup_check(box, tmp_path)
    assert p.returncode == 0, p.stderr
    assert "note: LIGGGHTS not found" in p.stdout and "reference engine" in p.stdout
    assert "--check: prerequisites found; would install silowf[test]" in p.stdout
    assert not (tmp_path / "venv").exists()


def test_setup_uses_or_refuses_silowf_liggghts(tmp_path):
    box = _toolbox(tmp_path, "g++", "make")
    fake = tmp_path / "not-executable"
    fake.write_text("")
    bad = _setup_check(box, tmp_path, SILOWF_LIGGGHTS=str(fake))
    assert bad.returncode == 1 and "is not an executable file" in bad.stderr
    real = shutil.which("liggghts")
    if real:
        ok = _setup_check(box, tmp_path, SILOWF_LIGGGHTS=real)
        assert ok.returncode == 0 and f"LIGGGHTS: {real} (SILOWF_LIGGGHTS)" in ok.stdout


def _run(argv, cwd: Path, **kw) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env.update(kw.pop("env", {}))
    return subprocess.run([str(a) for a in argv], cwd=cwd, env=env, capture_output=True, text=True, **kw)


@pytest.mark.slow
def test_wheel_in_a_fresh_venv(tmp_path):
    wheels = tmp_path / "wheels"
    built = _run([sys.executable, "-m", "pip", "wheel", ROOT, "--no-build-isolation", "--no-deps", "-w", wheels,
                  "-C", f"build-dir={tmp_path / 'build'}"], cwd=tmp_path, timeout=3600)
    assert built.returncode == 0, built.stderr[-2000:]
    (whl,) = wheels.glob("silowf-*.whl")
    venv = tmp_path / "venv"
    assert _run([sys.executable, "-m", "venv", venv], cwd=tmp_path, timeout=600).returncode == 0
    py, silowf = venv / "bin" / "python", venv / "bin" / "silowf"
    inst = _run([py, "-m", "pip", "install", "-q", whl], cwd=tmp_path, timeout=3600)
    assert inst.returncode == 0, inst.stderr[-2000:]
    size_mb = int(_run(["du", "-sm", venv], cwd=tmp_path).stdout.split()[0])
    print(f"core venv from {whl.name}: {size_mb} MB")
    assert size_mb <= CORE_VENV_LIMIT_MB
    for heavy in ("scipy", "pyarrow", "lammps", "dask"):
        assert _run([py, "-c", f"import {heavy}"], cwd=tmp_path).returncode != 0, f"{heavy} is in the core"

    work = tmp_path / "empty"
    work.mkdir()
    ex = _run([silowf, "examples", "-o", "ex"], cwd=work, timeout=120)
    assert ex.returncode == 0, ex.stderr
    assert (work / "ex" / "scenes" / "ci-rods.yaml").read_bytes() == \
        (ROOT / "campaigns" / "scenes" / "ci-rods.yaml").read_bytes()
    rend = _run([silowf, "render", "ex/scenes/ci-rods.yaml", "-o", "deck"], cwd=work, timeout=300)
    assert rend.returncode == 0, rend.stderr
    assert (work / "deck" / "in.silo").is_file() and any((work / "deck" / "meshes").glob("*.stl"))
    doc = _run([silowf, "doctor"], cwd=work, timeout=300)
    assert doc.returncode == 0 and "reference  ok" in doc.stdout and "cg         ok" in doc.stdout, doc.stdout

    # build-liggghts from the wheel: the shipped patches are found (the recipe hash is the checkout's) ...
    from silowf.engines import build
    pkg = Path(_run([py, "-c", "import silowf, os; print(os.path.dirname(silowf.__file__))"],
                    cwd=work).stdout.strip())
    shipped = sorted(p.name for p in (pkg / "_data" / "liggghts-patches").glob("*.patch"))
    assert shipped == [p.name for p in build.patch_files()]
    cache = tmp_path / "cache"
    no_src = _run([silowf, "engines", "build-liggghts", "--superquadric", "--no-install-deps", "--source",
                   tmp_path / "absent.tar.xz"], cwd=work, env={"SILOWF_CACHE_DIR": str(cache)}, timeout=600)
    if "missing build tools" not in no_src.stderr:  # the tools are there: it got as far as the source
        assert no_src.returncode == 1 and "absent.tar.xz: no such file" in no_src.stderr, no_src.stderr
    # ... and a wheel without them says they are not found (before any download), not "cannot write"
    (pkg / "_data" / "liggghts-patches").rename(pkg / "_data" / "patches.off")
    fresh = tmp_path / "cache-fresh"
    gone = _run([silowf, "engines", "build-liggghts", "--superquadric", "--no-install-deps"], cwd=work,
                env={"SILOWF_CACHE_DIR": str(fresh)}, timeout=600)
    assert gone.returncode == 1 and "LIGGGHTS patches not found" in gone.stderr, gone.stderr
    assert "cannot write" not in gone.stderr and not fresh.exists()
