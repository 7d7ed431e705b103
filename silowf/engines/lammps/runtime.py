"""The LAMMPS engine's runtime: the MPI library of the PyPI ``mpich`` wheel, the ``lammps`` module, what
``silowf doctor`` reports about it (:func:`lammps_info`), and the child process's command and environment.

The wheel's ``liblammps.so`` needs ``libmpi.so.12``, which the PyPI ``mpich`` wheel installs under the
environment's ``lib/``. Setting ``LD_LIBRARY_PATH`` from Python is too late, so :func:`load_mpi_runtime`
loads that library with ``RTLD_GLOBAL`` before ``lammps`` is imported; users never set anything.
"""

from __future__ import annotations

import ctypes
import functools
import importlib.metadata
import importlib.util
import json
import os
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ...errors import EngineNotAvailable

#: LAMMPS packages the silo input uses.
REQUIRED_PACKAGES = ("GRANULAR", "RIGID", "EXTRA-FIX")
#: Styles the silo input uses (category, name).
REQUIRED_STYLES = (("pair", "granular"), ("fix", "wall/gran"), ("fix", "wall/gran/region"),
                   ("fix", "rigid/small"), ("fix", "external"), ("fix", "evaporate"), ("fix", "property/atom"),
                   ("compute", "rigid/local"), ("compute", "ke/rigid"), ("compute", "pair/local"),
                   ("compute", "property/local"))

#: The child process (:mod:`silowf.engines.lammps.child`), run as ``python -m``.
CHILD_MODULE = "silowf.engines.lammps.child"


def mpi_library_path() -> Path | None:
    """``libmpi.so.12`` of the PyPI ``mpich`` wheel, or None if that wheel is not installed."""
    try:
        files = importlib.metadata.files("mpich") or []
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in files:
        if str(f).endswith("libmpi.so.12"):
            p = Path(f.locate()).resolve()
            if p.is_file():
                return p
    return None


_MPI_HANDLE: ctypes.CDLL | None = None


def load_mpi_runtime() -> Path | None:
    """Load the mpich wheel's libmpi globally so that ``liblammps.so`` resolves against it.

    Returns the library's path (None if no mpich wheel is installed: then a system libmpi.so.12 on the
    loader path, if any, is used). Safe to call more than once.
    """
    global _MPI_HANDLE
    path = mpi_library_path()
    if path is not None and _MPI_HANDLE is None:
        _MPI_HANDLE = ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
    return path


def import_lammps():
    """The ``lammps`` module, importable and loadable, or EngineNotAvailable saying how to install it."""
    if importlib.util.find_spec("lammps") is None:
        raise EngineNotAvailable("engine: LAMMPS is not installed; install it with "
                                 "'pip install \"lammps>=2025.7.22\" mpich' (or pip install 'silowf[lammps]')")
    load_mpi_runtime()
    try:
        import lammps
    except (ImportError, OSError) as e:  # pragma: no cover - broken installs
        raise EngineNotAvailable(f"engine: the lammps module cannot be loaded ({e}); "
                                 "install the MPI runtime with 'pip install mpich'") from None
    return lammps


@dataclass(frozen=True)
class LammpsInfo:
    """What ``silowf doctor`` reports about the LAMMPS module."""

    module: str
    version: str
    version_date: int
    packages: list[str] = field(default_factory=list)
    mpi_library: str | None = None
    missing_packages: list[str] = field(default_factory=list)
    missing_styles: list[str] = field(default_factory=list)


def _version_string(date: int) -> str:
    import datetime
    try:
        return datetime.datetime.strptime(str(date), "%Y%m%d").strftime("%-d %b %Y")
    except ValueError:
        return str(date)


@functools.lru_cache(maxsize=1)
def _info_in_child() -> dict[str, Any]:
    from ...process import run_probe
    code = ("import json,sys; from silowf.engines.lammps.runtime import probe; print('SILOWF_INFO '+json.dumps(probe()))")
    try:  # in a temporary folder: nothing is written, or imported, from the caller's folder
        out = run_probe([sys.executable, "-c", code], timeout_s=120, env=child_env())
    except (OSError, subprocess.TimeoutExpired) as e:
        raise EngineNotAvailable(f"engine: cannot start LAMMPS ({e})") from None
    for line in out.stdout.splitlines():
        if line.startswith("SILOWF_INFO "):
            return json.loads(line[len("SILOWF_INFO "):])
    tail = (out.stderr or out.stdout).strip().splitlines()[-3:]
    raise EngineNotAvailable(f"engine: LAMMPS does not start: {' | '.join(tail) or out.returncode}")


def probe() -> dict[str, Any]:
    """What :func:`lammps_info` reports, measured in this process (run in a child by ``_info_in_child``)."""
    lammps = import_lammps()
    lmp = lammps.lammps(cmdargs=["-screen", "none", "-log", "none", "-nocite"])
    try:
        pkgs = list(lmp.installed_packages)
        missing_styles = [f"{cat} {name}" for cat, name in REQUIRED_STYLES if not lmp.has_style(cat, name)]
        return {"module": lammps.__file__, "version_date": int(lmp.version()), "packages": pkgs,
                "mpi_library": str(mpi_library_path()) if mpi_library_path() else None,
                "missing_styles": missing_styles}
    finally:
        lmp.close()


def lammps_info() -> LammpsInfo:
    """Version and installed packages of the ``lammps`` module (probed once, in a child process).

    Raises EngineNotAvailable if the module is missing or cannot start. ``missing_packages`` /
    ``missing_styles`` list what the silo input needs and this build lacks (empty when usable).
    """
    if importlib.util.find_spec("lammps") is None:
        import_lammps()  # raises with the install hint
    d = _info_in_child()
    return LammpsInfo(module=d["module"], version=_version_string(d["version_date"]),
                      version_date=d["version_date"], packages=d["packages"], mpi_library=d["mpi_library"],
                      missing_packages=[p for p in REQUIRED_PACKAGES if p not in d["packages"]],
                      missing_styles=d["missing_styles"])


def mpiexec_path() -> str | None:
    """The mpich wheel's ``mpiexec`` (beside this Python), for ranks > 1."""
    cands = [Path(sys.executable).parent / "mpiexec", Path(sys.prefix) / "bin" / "mpiexec"]
    lib = mpi_library_path()
    if lib is not None:
        cands.append(lib.parent.parent / "bin" / "mpiexec")
    for c in cands:
        if c.is_file() and os.access(c, os.X_OK):
            return str(c)
    return None


def child_env() -> dict[str, str]:
    """The child's environment: this silowf first on ``PYTHONPATH``, one OpenMP thread, unbuffered output."""
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[3])
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.setdefault("OMP_NUM_THREADS", "1")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def child_command(run_dir: Path, ranks: int = 1) -> list[str]:
    """argv of the child that runs ``run_dir``'s input (never through a shell)."""
    argv = [sys.executable, "-u", "-m", CHILD_MODULE, str(run_dir)]
    if ranks <= 1:
        return argv
    launcher = mpiexec_path()
    if launcher is None:
        raise EngineNotAvailable(f"--np {ranks}: the mpich wheel's mpiexec was not found; "
                                 "'pip install mpich' or run with --np 1")
    return [launcher, "-n", str(ranks), *argv]
