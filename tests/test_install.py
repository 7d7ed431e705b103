"""Installing silowf: scripts/setup.sh's checks (fast), and the wheel in a fresh venv (slow).

The slow test is issue #24's "done when": from a wheel in a fresh venv, in an empty folder, `silowf examples`,
`silowf render`, `silowf doctor` work, `engines build-liggghts` finds the shipped patches (and names them
as missing when they are gone), and the core venv is at most 500 MB (`du -sm`).

Its two costly steps are kept in silowf's cache folder (``test-wheel/``) between runs: the wheel's CMake build
tree, one per checkout folder (rebuilt incrementally: ~7 CPU-s instead of a full compile), and, one per set of
requirements the wheel declares, a venv made by ``pip install`` of the wheel with silowf uninstalled again. Each
run builds the wheel, hard-links that venv into a new folder, installs the wheel there with ``--no-deps`` and
``pip check``s it: a fresh venv holding exactly what the wheel brings, without installing the same dependencies
every time.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import os
import shutil
import subprocess
import sys
import zipfile
from collections.abc import Iterator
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


@contextlib.contextmanager
def _locked(folder: Path) -> Iterator[None]:
    """``folder`` created and held by this process alone (another session's test waits)."""
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / "lock", "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        yield


def _requirements(whl: Path) -> list[str]:
    """The ``Requires-Dist`` lines of a wheel's METADATA."""
    with zipfile.ZipFile(whl) as z:
        meta = next(n for n in z.namelist() if n.endswith(".dist-info/METADATA"))
        lines = z.read(meta).decode().splitlines()
    return sorted(line.split(":", 1)[1].strip() for line in lines if line.startswith("Requires-Dist:"))


def _dependencies_venv(whl: Path, cache: Path, tmp_path: Path) -> Path:
    """A venv of what ``pip install whl`` brings besides silowf, made once per Python and requirements."""
    key = hashlib.sha256("\n".join([sys.version, *_requirements(whl)]).encode()).hexdigest()[:16]
    ready = cache / f"deps-venv-{key}"
    if not ready.is_dir():
        for old in cache.glob("deps-venv-*"):
            shutil.rmtree(old)
        partial = cache / "deps-venv.partial"
        shutil.rmtree(partial, ignore_errors=True)
        assert _run([sys.executable, "-m", "venv", partial], cwd=tmp_path, timeout=600).returncode == 0
        inst = _run([partial / "bin" / "python", "-m", "pip", "install", "-q", whl], cwd=tmp_path, timeout=3600)
        assert inst.returncode == 0, inst.stderr[-2000:]
        assert _run([partial / "bin" / "python", "-m", "pip", "uninstall", "-y", "-q", "silowf"],
                    cwd=tmp_path, timeout=600).returncode == 0
        partial.rename(ready)
    return ready


def _link(src: str, dst: str) -> None:
    """A hard link where the cache and the test share a file system, else a copy (nothing in the test writes
    into a dependency's files)."""
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


@pytest.mark.slow
def test_wheel_in_a_fresh_venv(tmp_path):
    from silowf.cachedir import cache_root

    cache = cache_root() / "test-wheel"
    wheels, venv = tmp_path / "wheels", tmp_path / "venv"
    with _locked(cache):
        build = cache / f"build-{hashlib.sha256(str(ROOT).encode()).hexdigest()[:16]}"  # CMake's tree: per checkout
        built = _run([sys.executable, "-m", "pip", "wheel", ROOT, "--no-build-isolation", "--no-deps", "-w",
                      wheels, "-C", f"build-dir={build}"], cwd=tmp_path, timeout=3600)
        assert built.returncode == 0, built.stderr[-2000:]
        (whl,) = wheels.glob("silowf-*.whl")
        shutil.copytree(_dependencies_venv(whl, cache, tmp_path), venv, symlinks=True, copy_function=_link)
    py, silowf = venv / "bin" / "python", venv / "bin" / "silowf"
    inst = _run([py, "-m", "pip", "install", "-q", "--no-deps", whl], cwd=tmp_path, timeout=3600)
    assert inst.returncode == 0, inst.stderr[-2000:]
    check = _run([py, "-m", "pip", "check"], cwd=tmp_path, timeout=600)
    assert check.returncode == 0, check.stdout + check.stderr   # every requirement of the wheel is there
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
    from silowf.engines.liggghts import build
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
