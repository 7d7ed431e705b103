"""The LIGGGHTS runtime: finding the binary (and the registered superquadric build), what it was compiled with,
the MPI launcher, and the command that runs a deck."""

from __future__ import annotations

import functools
import json
import os
import re
import shlex
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

from ...cachedir import cache_root
from ...errors import EngineNotAvailable, InputError
from ...process import run_probe
from ...rundir import LIGGGHTS_LOG

#: Environment variable naming a LIGGGHTS binary to use instead of ``liggghts`` on PATH.
BINARY_ENV = "SILOWF_LIGGGHTS"
#: Environment variable naming a superquadric-enabled binary (overrides the registered build).
SUPERQUADRIC_ENV = "SILOWF_LIGGGHTS_SUPERQUADRIC"
#: How to get a superquadric-enabled binary (named in error messages).
BUILD_COMMAND = "silowf engines build-liggghts --superquadric"
#: The MPI launcher that matches Debian's LIGGGHTS (linked to OpenMPI); plain ``mpirun`` may be MPICH.
MPI_LAUNCHERS = ("mpirun.openmpi", "mpirun")
#: Environment variable with the MPI launcher for ``ranks > 1`` as a command template, ``{np}`` standing for
#: the ranks: ``srun``, ``mpirun -np {np}``, ``mpiexec -n {np} --bind-to core`` (default: MPI_LAUNCHERS).
MPI_LAUNCHER_ENV = "SILOWF_MPI_LAUNCHER"
#: OpenMPI refuses to start as root without this flag; it is added only when running as root.
ROOT_ONLY_FLAGS = ("--allow-run-as-root",)
_LAUNCHER_WORD = re.compile(r"[A-Za-z0-9_./+@%:=,{}-]+", re.ASCII)
#: The superquadric build's folder in silowf's cache folder, and its registry file there (written by
#: :func:`silowf.engines.liggghts.build.build`).
SUBDIR = "liggghts-superquadric"
REGISTRY_NAME = "build.json"


@dataclass(frozen=True)
class LiggghtsInfo:
    """Version and compiled styles of one LIGGGHTS binary (from ``liggghts -h``)."""

    binary: str
    version: str
    styles: dict[str, list[str]] = field(default_factory=dict)

    @property
    def atom_styles(self) -> list[str]:
        return self.styles.get("Atom styles", [])

    def has_style(self, section: str, name: str) -> bool:
        return any(name in v for k, v in self.styles.items() if k.startswith(section))

    @property
    def has_superquadric(self) -> bool:
        """True only if ``atom_style superquadric`` exists (a listed surface model is not enough)."""
        return "superquadric" in self.atom_styles

    @property
    def has_multisphere(self) -> bool:
        return self.has_style("Fix styles", "multisphere")


def superquadric_binary() -> str | None:
    """The superquadric-enabled LIGGGHTS: ``$SILOWF_LIGGGHTS_SUPERQUADRIC``, else the build registered by
    ``silowf engines build-liggghts --superquadric`` (``~/.cache/silowf/liggghts-superquadric/build.json``);
    None if neither names an executable file."""
    cand = os.environ.get(SUPERQUADRIC_ENV)
    if not cand:
        rec = read_registry() or {}
        cand = rec.get("binary") if rec.get("superquadric") else None
    if cand and Path(cand).is_file() and os.access(cand, os.X_OK):
        return str(Path(cand).resolve())
    return None


def cache_dir() -> Path:
    """``liggghts-superquadric`` in silowf's cache folder (:func:`silowf.cachedir.cache_root`)."""
    return cache_root() / SUBDIR


def registry_path() -> Path:
    return cache_dir() / REGISTRY_NAME


def read_registry() -> dict | None:
    """The registered build's record, or None."""
    try:
        return json.loads(registry_path().read_text())
    except (OSError, ValueError):
        return None


def find_binary(representation: str | None = None) -> str:
    """Path of the LIGGGHTS binary, or EngineNotAvailable with how to install it.

    ``representation="superquadric"`` prefers the superquadric build (:func:`superquadric_binary`) and
    falls back to the default binary (which check_scene_supported then rejects with the build command);
    any other value gives the default binary, as before.
    """
    if representation == "superquadric":
        sq = superquadric_binary()
        if sq:
            return sq
    cand = os.environ.get(BINARY_ENV) or shutil.which("liggghts")
    if not cand or not (Path(cand).is_file() and os.access(cand, os.X_OK)):
        where = f"${BINARY_ENV}={cand!r}" if os.environ.get(BINARY_ENV) else "'liggghts' on PATH"
        raise EngineNotAvailable(
            f"engine: LIGGGHTS not found ({where}); install it with 'apt-get install --no-install-recommends "
            f"liggghts' (Debian/Ubuntu), 'module load liggghts' or 'spack load liggghts' on a cluster, or set "
            f"{BINARY_ENV} to the binary (docs/install.md)")
    return str(Path(cand).resolve())


@functools.lru_cache(maxsize=8)
def _info_for(binary: str) -> LiggghtsInfo:
    """Parse ``binary -h`` (which exits with status 1 even when it works); EngineNotAvailable naming the
    reason if it prints no version line (it did not start: a missing library, a crash, not LIGGGHTS)."""
    try:
        proc = run_probe([binary, "-h", "-log", "none"])  # -log none: no ./log.liggghts
    except (OSError, subprocess.TimeoutExpired) as e:
        raise EngineNotAvailable(f"engine: cannot run {binary} -h ({e})") from None
    out = proc.stdout
    m = re.search(r"LIGGGHTS \(Version ([^,)]+)", out)
    if not m:
        said = (proc.stderr.strip() or out.strip()).splitlines()[-1:] or ["no output"]
        raise EngineNotAvailable(f"engine: {binary} -h failed: no LIGGGHTS version line (exit status "
                                 f"{proc.returncode}: {said[0][:200]})")
    styles: dict[str, list[str]] = {}
    current = None
    for line in out.splitlines():
        h = re.match(r"^\* (.+?):?\s*$", line)
        if h:
            current = h.group(1).rstrip(":")
            styles[current] = []
        elif current and line.strip():
            if line.startswith(("-", "Command line")):
                continue
            styles[current].extend(line.split())
    return LiggghtsInfo(binary=binary, version=m.group(1).strip(), styles=styles)


def info(binary: str | None = None, representation: str | None = None) -> LiggghtsInfo:
    """Describe the LIGGGHTS binary (cached per path); ``representation`` picks it as find_binary does."""
    return _info_for(binary or find_binary(representation))


def launcher_in_use() -> str | None:
    """What ``--np N`` launches through, as ``silowf doctor`` shows it: ``$SILOWF_MPI_LAUNCHER``'s template if
    set, else the launcher found on PATH (None: none)."""
    template = os.environ.get(MPI_LAUNCHER_ENV)
    return f"{template} (${MPI_LAUNCHER_ENV})" if template else mpi_launcher()


def mpi_launcher() -> str | None:
    for name in MPI_LAUNCHERS:
        path = shutil.which(name)
        if path:
            return path
    return None


def command(deck: Path, ranks: int = 1, binary: str | None = None) -> list[str]:
    """argv that runs ``deck`` (never through a shell); ``ranks`` > 1 goes through :func:`launcher_argv`."""
    binary = binary or find_binary()
    argv = [binary, "-in", deck.name, "-log", LIGGGHTS_LOG, "-nocite"]
    # LIGGGHTS' stdout is block-buffered into a pipe, and MPI_Abort on an error discards the buffer (and
    # with it the ERROR line); line buffering keeps every line.
    stdbuf = shutil.which("stdbuf")
    if stdbuf:
        argv = [stdbuf, "-oL", "-eL", *argv]
    if ranks <= 1:
        return argv
    return [*launcher_argv(ranks), *argv]


def launcher_problem(template: str) -> str | None:
    """Why ``template`` is not an MPI launcher command (None: it is one)."""
    try:
        words = shlex.split(template)
    except ValueError as e:
        return f"{template!r} is not an MPI launcher command ({e}): {_LAUNCHER_HELP}"
    bad = [w for w in words if not _LAUNCHER_WORD.fullmatch(w)]
    if not words or bad:
        return f"{template!r} is not an MPI launcher command ({f'{bad[0]!r}' if bad else 'empty'}): {_LAUNCHER_HELP}"
    return None


_LAUNCHER_HELP = "give words of letters, digits and '_./+@%:=,-', {np} for the ranks, e.g. 'srun' or 'mpirun -np {np}'"


def parse_launcher(template: str, where: str = f"${MPI_LAUNCHER_ENV}") -> list[str]:
    """The words of an MPI launcher template (InputError naming ``where`` if it is not one)."""
    why = launcher_problem(template)
    if why:
        raise InputError(f"{where}: {why}")
    return shlex.split(template)


def launcher_argv(ranks: int, template: str | None = None, as_root: bool | None = None) -> list[str]:
    """The launcher's argv for ``ranks`` ranks: ``template`` (else ``$SILOWF_MPI_LAUNCHER``) with ``{np}``
    replaced, else OpenMPI's ``mpirun -np N --oversubscribe``; ``--allow-run-as-root`` only as root."""
    template = os.environ.get(MPI_LAUNCHER_ENV) if template is None else template
    if template:
        words = [w.replace("{np}", str(ranks)) for w in parse_launcher(template)]
        exe = shutil.which(words[0])
        if exe is None:
            raise EngineNotAvailable(f"--np {ranks}: the MPI launcher {words[0]!r} (${MPI_LAUNCHER_ENV}="
                                     f"{template!r}) is not on PATH")
        argv = [exe, *words[1:]]
    else:
        exe = mpi_launcher()
        if exe is None:
            raise EngineNotAvailable(f"--np {ranks}: no MPI launcher found ({', '.join(MPI_LAUNCHERS)}); "
                                     f"install openmpi-bin, set ${MPI_LAUNCHER_ENV}, or run with --np 1")
        openmpi = "openmpi" in exe or _is_openmpi(exe)
        argv = [exe, "-np", str(ranks), *(["--oversubscribe"] if openmpi else [])]
    as_root = (hasattr(os, "geteuid") and os.geteuid() == 0) if as_root is None else as_root
    if as_root and ("openmpi" in exe or _is_openmpi(exe)):
        argv[1:1] = [f for f in ROOT_ONLY_FLAGS if f not in argv]
    return argv


@functools.lru_cache(maxsize=4)
def _is_openmpi(launcher: str) -> bool:
    try:
        out = run_probe([launcher, "--version"], timeout_s=30)
        return "Open MPI" in out.stdout + out.stderr
    except (OSError, subprocess.TimeoutExpired):
        return False


def check_scene_supported(shape: str, representation: str, binary: str | None = None) -> None:
    """Raise EngineNotAvailable if this build cannot run the scene's grain representation."""
    if shape != "rod":
        return
    if representation not in ("multisphere", "superquadric"):
        raise InputError(f"grains.representation: LIGGGHTS runs rods as 'multisphere' or 'superquadric' "
                         f"(got {representation!r})")
    inf = info(binary, representation)
    if representation == "superquadric" and not inf.has_superquadric:
        raise EngineNotAvailable(
            f"grains.representation: 'superquadric' needs a LIGGGHTS built with atom_style superquadric; "
            f"{inf.binary} (version {inf.version}) has atom styles {', '.join(inf.atom_styles)}. "
            f"Build one (about 8 CPU-minutes, into ~/.cache/silowf) with '{BUILD_COMMAND}', or set "
            f"{SUPERQUADRIC_ENV} to such a binary; or use representation 'multisphere'")
    if representation == "multisphere" and not inf.has_multisphere:
        raise EngineNotAvailable(f"grains.representation: {inf.binary} lacks fix multisphere")

