"""Build LIGGGHTS 3.8.0 with superquadric particles into a user cache directory, and register it.

``silowf engines build-liggghts --superquadric`` (see :mod:`silowf.engines.cli`) runs :func:`build`. It never
runs implicitly. Steps, all reproducible from this repository's files:

1. build tools: ``g++``, ``make``, ``patch``, ``tar``/``xz`` and OpenMPI's ``mpicxx`` (``libopenmpi-dev``);
   when they are missing and we are root they are installed with ``apt-get install``, otherwise the error
   names the command to run;
2. source: Debian's ``liggghts`` source package, fetched with ``apt-get source --download-only`` through a
   private apt configuration (a ``deb-src`` entry for the running release, lists under the cache
   directory — the system's apt sources are not touched). Debian's own patch tarball is not always served
   (404); only the upstream tarball ``liggghts_3.8.0+repack1.orig.tar.xz`` is used, and its SHA-256 is
   checked against the value pinned here. ``--source FILE`` gives the tarball directly (offline builds);
3. the patches in ``scripts/liggghts-patches/`` (GCC 12 fixes, GNU make ≥ 4.3 fix of ``Makefile.auto``,
   a VTK guard, and ``compute property/atom quat1..quat4`` for superquadrics);
4. ``style_contact_model.whitelist``: only the contact models silowf's decks use (hooke/stiffness with
   history or no_history tangential, cohesion and rolling off, default or superquadric surface);
5. ``make auto`` with ``USE_SUPERQUADRICS = "ON"`` (``-DSUPERQUADRIC_ACTIVE_FLAG -DNONSPHERICAL_ACTIVE_FLAG``;
   the beta function comes from C++17 ``std::beta``), MPI on, VTK/JPG off;
6. the binary is copied to ``PREFIX/bin/liggghts`` (default prefix: the cache directory), checked with
   ``liggghts -h`` (``atom_style superquadric`` must be listed), and recorded in ``build.json`` in the
   cache directory (with the build's wall and CPU time and its disk use), which
   :func:`silowf.engines.liggghts.runtime.superquadric_binary` reads.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from ...errors import EngineNotAvailable, InputError, SilowfError
from .runtime import REGISTRY_NAME, _info_for, cache_dir, read_registry

VERSION = "3.8.0"
DEBIAN_SOURCE = "liggghts"
ORIG_TARBALL = "liggghts_3.8.0+repack1.orig.tar.xz"
#: SHA-256 of the upstream tarball as listed in Debian's liggghts_3.8.0+repack1-9.dsc (bookworm).
ORIG_SHA256 = "c18721d9a870c5170f03b91e4f1ffe13335c66ed1f0ff2c64ebd3be91c37867a"
SOURCE_DIR = "LIGGGHTS-PUBLIC-3.8.0"

#: The contact-model combinations compiled in (``GRAN_MODEL(normal, tangential, cohesion, rolling, surface)``).
WHITELIST = [
    f"GRAN_MODEL(HOOKE_STIFFNESS, {tang}, COHESION_OFF, ROLLING_OFF, {surf})"
    for surf in ("SURFACE_DEFAULT", "SURFACE_SUPERQUADRIC")
    for tang in ("TANGENTIAL_HISTORY", "TANGENTIAL_NO_HISTORY")
]

#: ``MAKE/Makefile.user`` settings (everything else as in upstream's Makefile.user_default).
MAKEFILE_USER = {
    "USE_MPI": '"ON"', "USE_CATALYST": '"OFF"', "USE_VTK": '"OFF"', "USE_SUPERQUADRICS": '"ON"',
    "USE_JPG": '"OFF"', "USE_FPIC": '"OFF"', "USE_DEBUG": '"OFF"', "USE_PROFILE": '"OFF"',
    "USE_CONVEX": '"OFF"', "USE_GZIP": '"OFF"', "USE_XDR": '"OFF"', "USE_MFEM": '"OFF"',
    "BUILD_LIBRARIES": '"NONE"',
}

#: Debian packages providing the tools below.
BUILD_PACKAGES = ["g++", "make", "patch", "xz-utils", "libopenmpi-dev", "openmpi-bin"]
REQUIRED_TOOLS = {"g++": "g++", "make": "make", "patch": "patch", "xz": "xz-utils", "mpicxx": "libopenmpi-dev"}


@dataclass(frozen=True)
class BuildPaths:
    cache: Path
    prefix: Path

    @property
    def downloads(self) -> Path:
        return self.cache / "downloads"

    @property
    def apt(self) -> Path:
        return self.cache / "apt"

    @property
    def work(self) -> Path:
        return self.cache / "build"

    @property
    def binary(self) -> Path:
        return self.prefix / "bin" / "liggghts"

    @property
    def registry(self) -> Path:
        return self.cache / REGISTRY_NAME


def patches_dir() -> Path:
    """``scripts/liggghts-patches`` of the source tree (or the copy installed in the package; see silowf.resources)."""
    from ...resources import patches_dir as _patches_dir
    return _patches_dir()


def patch_files() -> list[Path]:
    return sorted(patches_dir().glob("*.patch"))


def recipe_hash() -> str:
    """Identity of the build recipe: source checksum, patches, whitelist and make settings."""
    h = hashlib.sha256()
    h.update(ORIG_SHA256.encode())
    for p in patch_files():
        h.update(p.name.encode())
        h.update(p.read_bytes())
    h.update("\n".join(WHITELIST).encode())
    h.update(json.dumps(MAKEFILE_USER, sort_keys=True).encode())
    return h.hexdigest()[:16]


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


MPI_PROBE = "#include <mpi.h>\nint main(int c, char** v) { MPI_Init(&c, &v); MPI_Finalize(); return 0; }\n"


def mpicxx_links(mpicxx: str = "mpicxx") -> bool:
    """Whether ``mpicxx`` compiles and links a minimal MPI program (Debian's openmpi-bin ships the
    wrapper without the headers and link libraries of libopenmpi-dev, which LIGGGHTS' make needs)."""
    with tempfile.TemporaryDirectory(prefix="silowf-mpi-") as d:
        src = Path(d) / "probe.cpp"
        src.write_text(MPI_PROBE)
        try:
            proc = subprocess.run([mpicxx, str(src), "-o", str(Path(d) / "probe")], stdin=subprocess.DEVNULL,
                                  capture_output=True, timeout=120)
        except (OSError, subprocess.TimeoutExpired):
            return False
        return proc.returncode == 0


def missing_tools() -> dict[str, str]:
    """Tools not on PATH (or, for mpicxx, unable to link an MPI program) → the Debian package to install."""
    miss = {tool: pkg for tool, pkg in REQUIRED_TOOLS.items() if shutil.which(tool) is None}
    if "mpicxx" not in miss and "g++" not in miss and not mpicxx_links():
        miss["mpicxx"] = REQUIRED_TOOLS["mpicxx"]
    return miss


def install_command(packages: list[str]) -> list[str]:
    return ["apt-get", "install", "-y", "--no-install-recommends", *packages]


def _is_root() -> bool:
    return hasattr(os, "geteuid") and os.geteuid() == 0


def ensure_tools(install: bool, log: Callable[[str], None]) -> None:
    """Install missing build tools with apt when root (and ``install``); else raise naming the command."""
    miss = missing_tools()
    if not miss:
        return
    pkgs = sorted(set(miss.values()))
    cmd = install_command(pkgs)
    if install and _is_root() and shutil.which("apt-get"):
        log(f"installing build dependencies: {' '.join(cmd)}")
        env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
        proc = subprocess.run(cmd, env=env, stdin=subprocess.DEVNULL, capture_output=True, text=True)
        if proc.returncode != 0:
            subprocess.run(["apt-get", "update"], env=env, stdin=subprocess.DEVNULL, capture_output=True)
            proc = subprocess.run(cmd, env=env, stdin=subprocess.DEVNULL, capture_output=True, text=True)
        if proc.returncode != 0:
            raise EngineNotAvailable(f"build-liggghts: '{' '.join(cmd)}' failed: {proc.stderr.strip()[-400:]}")
        miss = missing_tools()
        if not miss:
            return
    raise EngineNotAvailable(
        f"build-liggghts: missing build tools {', '.join(sorted(miss))}; install them with "
        f"'sudo {' '.join(install_command(sorted(set(miss.values()))))}' and run the command again")


def _release_codename() -> str:
    try:
        for line in Path("/etc/os-release").read_text().splitlines():
            if line.startswith("VERSION_CODENAME="):
                return line.split("=", 1)[1].strip().strip('"') or "bookworm"
    except OSError:
        pass
    return "bookworm"


def apt_options(paths: BuildPaths) -> list[str]:
    """apt options for a private configuration: one deb-src entry, lists and state under the cache."""
    return ["-o", f"Dir::Etc::SourceList={paths.apt / 'sources.list'}",
            "-o", "Dir::Etc::SourceParts=/nonexistent",
            "-o", f"Dir::State::Lists={paths.apt / 'lists'}",
            "-o", f"Dir::Cache={paths.apt / 'cache'}",
            "-o", "APT::Sandbox::User=root" if _is_root() else "Debug::NoLocking=1"]


def fetch_source(paths: BuildPaths, log: Callable[[str], None], source: Path | None = None) -> Path:
    """The verified upstream tarball: ``source``, a cached copy, or ``apt-get source --download-only``."""
    paths.downloads.mkdir(parents=True, exist_ok=True)
    target = paths.downloads / ORIG_TARBALL
    if source is not None:
        source = Path(source)
        if not source.is_file():
            raise SilowfError(f"--source {source}: no such file")
        digest = sha256_file(source)
        if digest != ORIG_SHA256:
            raise SilowfError(f"--source {source}: SHA-256 {digest} is not the pinned {ORIG_SHA256} of {ORIG_TARBALL}")
        if source.resolve() != target.resolve():
            shutil.copyfile(source, target)
        return target
    if target.is_file() and sha256_file(target) == ORIG_SHA256:
        log(f"source: cached {target}")
        return target
    if shutil.which("apt-get") is None:
        raise EngineNotAvailable(f"build-liggghts: apt-get not found; download {ORIG_TARBALL} (Debian source package "
                                 f"'{DEBIAN_SOURCE}') and pass it with --source FILE")
    (paths.apt / "lists" / "partial").mkdir(parents=True, exist_ok=True)
    (paths.apt / "cache" / "archives" / "partial").mkdir(parents=True, exist_ok=True)
    keyring = "/usr/share/keyrings/debian-archive-keyring.gpg"
    signed = f"[signed-by={keyring}] " if Path(keyring).is_file() else ""
    (paths.apt / "sources.list").write_text(
        f"deb-src {signed}http://deb.debian.org/debian {_release_codename()} main\n")
    opts = apt_options(paths)
    log("source: apt-get update (private deb-src list)")
    up = subprocess.run(["apt-get", *opts, "update"], stdin=subprocess.DEVNULL, capture_output=True, text=True)
    if up.returncode != 0:
        raise EngineNotAvailable(f"build-liggghts: apt-get update for the deb-src list failed: "
                                 f"{up.stderr.strip()[-400:]}; pass the tarball with --source FILE")
    log(f"source: apt-get source --download-only {DEBIAN_SOURCE}")
    got = subprocess.run(["apt-get", *opts, "source", "--download-only", DEBIAN_SOURCE], cwd=paths.downloads,
                         stdin=subprocess.DEVNULL, capture_output=True, text=True)
    # Debian's patch tarball (…-9.debian.tar.xz) has been answered with 404 while the upstream tarball was
    # served; apt then fails overall, but the upstream tarball is all this build needs.
    if not target.is_file():
        raise EngineNotAvailable(f"build-liggghts: apt-get source did not deliver {ORIG_TARBALL} "
                                 f"({got.stderr.strip()[-400:]}); pass it with --source FILE")
    if got.returncode != 0:
        log("source: apt-get reported an error for another part of the source package "
            "(Debian's patch tarball); the upstream tarball arrived and is used")
    shutil.rmtree(paths.apt, ignore_errors=True)  # ~20 MB of package lists, fetched again if ever needed
    digest = sha256_file(target)
    if digest != ORIG_SHA256:
        target.unlink()
        raise SilowfError(f"build-liggghts: {ORIG_TARBALL} has SHA-256 {digest}, not the pinned {ORIG_SHA256}")
    return target


def prepare_tree(tarball: Path, work: Path, log: Callable[[str], None]) -> Path:
    """Fresh extraction, patches applied, whitelist and Makefile.user written; returns ``src/``."""
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    with tarfile.open(tarball) as tf:
        try:
            tf.extractall(work, filter="data")
        except TypeError:  # Python < 3.11.4
            tf.extractall(work)
    root = work / SOURCE_DIR
    if not root.is_dir():
        raise SilowfError(f"build-liggghts: {tarball} did not contain {SOURCE_DIR}/")
    for p in patch_files():
        log(f"patch: {p.name}")
        proc = subprocess.run(["patch", "-p1", "--forward", "--batch", "-i", str(p)], cwd=root,
                              stdin=subprocess.DEVNULL, capture_output=True, text=True)
        if proc.returncode != 0:
            raise SilowfError(f"build-liggghts: patch {p.name} does not apply: {proc.stdout.strip()[-400:]}")
    src = root / "src"
    (src / "style_contact_model.whitelist").write_text("\n".join(WHITELIST) + "\n")
    default = (src / "MAKE" / "Makefile.user_default").read_text().splitlines()
    out = []
    for line in default:
        key = line.split("=", 1)[0].strip() if "=" in line and not line.lstrip().startswith("#") else None
        out.append(f"{key} = {MAKEFILE_USER[key]}" if key in MAKEFILE_USER else line)
    mpi_lib = _mpi_libdir()
    out += ["", "# silowf", "MPICXX_USR=mpicxx"] + ([f"MPI_LIB_USR={mpi_lib}"] if mpi_lib else [])
    (src / "MAKE" / "Makefile.user").write_text("\n".join(out) + "\n")
    return src


def _mpi_libdir() -> str | None:
    """OpenMPI's library directory (Makefile.auto's link test needs MPI_LIB to be non-empty)."""
    try:
        out = subprocess.run(["mpicxx", "--showme:libdirs"], capture_output=True, text=True,
                             stdin=subprocess.DEVNULL, timeout=30).stdout.split()
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out[0] if out else None


def _du(path: Path) -> int:
    total = 0
    for root, _dirs, files in os.walk(path):
        for f in files:
            try:
                total += os.lstat(os.path.join(root, f)).st_size
            except OSError:
                pass
    return total


def check_install_target(binary: Path) -> None:
    """Refuse (exit 2, before anything is built) to replace a ``PREFIX/bin/liggghts`` that silowf did not
    install: only the binary recorded in silowf's own registry may be overwritten."""
    if not os.path.lexists(binary):
        return
    rec = read_registry() or {}
    if binary.is_symlink() or not binary.is_file() or rec.get("binary") != str(binary):
        raise InputError(f"--prefix: {binary} exists and was not installed by silowf; refusing to replace it "
                         "(choose another --prefix or remove it yourself)")


def up_to_date(prefix: str | Path | None = None) -> dict | None:
    """The registry record if it describes this recipe's binary at this prefix and the binary exists."""
    rec = read_registry()
    if not rec or rec.get("recipe") != recipe_hash():
        return None
    want = (Path(prefix).expanduser().resolve() if prefix else cache_dir()) / "bin" / "liggghts"
    if Path(rec.get("binary", "")) != want or not want.is_file():
        return None
    return rec


def build(prefix: str | Path | None = None, jobs: int | None = None, source: str | Path | None = None,
          install_deps: bool = True, keep_build: bool = False, force: bool = False,
          log: Callable[[str], None] = lambda s: print(s, flush=True)) -> dict:
    """Build, install and register the superquadric LIGGGHTS; returns the registry record.

    An existing build of the same recipe at the same prefix is kept (``force`` rebuilds)."""
    patch_files()  # the shipped patches (FileNotFoundError naming where it looked), before any download
    cache = cache_dir()
    paths = BuildPaths(cache=cache, prefix=Path(prefix).expanduser().resolve() if prefix else cache)
    if not force:
        rec = up_to_date(prefix)
        if rec is not None:
            log(f"up to date: {rec['binary']} (recipe {rec['recipe']}, built in {rec.get('make_wall_s')} s); "
                "--force rebuilds")
            return rec
    check_install_target(paths.binary)
    jobs = max(1, int(jobs or os.cpu_count() or 1))
    t0 = time.monotonic()
    ensure_tools(install_deps, log)
    tarball = fetch_source(paths, log, Path(source) if source else None)
    src = prepare_tree(tarball, paths.work, log)
    log(f"make auto -j {jobs} in {src} (log: {paths.work / 'make.log'}) — about 8 CPU-minutes")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t_make = time.monotonic()
    with open(paths.work / "make.log", "w") as mlog:
        proc = subprocess.run(["make", f"-j{jobs}", "auto", f"TMPFILE={paths.work / 'liggghtscompile.tmp'}"],
                              cwd=src, stdin=subprocess.DEVNULL, stdout=mlog, stderr=subprocess.STDOUT)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    make_wall = time.monotonic() - t_make
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    exe = src / "lmp_auto"
    if proc.returncode != 0 or not exe.is_file():
        tail = (paths.work / "make.log").read_text(errors="replace").splitlines()[-15:]
        raise SilowfError(f"build-liggghts: make auto failed (status {proc.returncode}); last lines of "
                          f"{paths.work / 'make.log'}:\n" + "\n".join(tail))
    build_bytes = _du(paths.work)
    paths.binary.parent.mkdir(parents=True, exist_ok=True)
    tmp = paths.binary.with_name("liggghts.tmp")
    shutil.copy2(exe, tmp)
    os.replace(tmp, paths.binary)
    _info_for.cache_clear()
    inf = _info_for(str(paths.binary))
    if not inf.has_superquadric:
        raise SilowfError(f"build-liggghts: {paths.binary} was built but lists no atom_style superquadric "
                          f"(atom styles: {', '.join(inf.atom_styles)})")
    if not keep_build:
        shutil.rmtree(paths.work / SOURCE_DIR, ignore_errors=True)
    record = {
        "binary": str(paths.binary), "version": inf.version, "liggghts_version": VERSION,
        "superquadric": True, "atom_styles": inf.atom_styles,
        "contact_models": WHITELIST, "patches": [p.name for p in patch_files()], "recipe": recipe_hash(),
        "source": {"package": DEBIAN_SOURCE, "file": ORIG_TARBALL, "sha256": ORIG_SHA256},
        "built_unix": time.time(), "host": platform.node(), "jobs": jobs,
        "make_wall_s": round(make_wall, 1), "make_cpu_s": round(cpu, 1),
        "total_wall_s": round(time.monotonic() - t0, 1),
        "disk_bytes": {"build_tree": build_bytes, "binary": paths.binary.stat().st_size,
                       "kept_build_tree": keep_build, "cache_now": _du(cache)},
        "python": sys.version.split()[0],
    }
    paths.registry.parent.mkdir(parents=True, exist_ok=True)
    tmpr = paths.registry.with_name(REGISTRY_NAME + ".tmp")
    tmpr.write_text(json.dumps(record, indent=1) + "\n")
    os.replace(tmpr, paths.registry)
    log(f"built {paths.binary} in {record['total_wall_s']:.0f} s wall (make: {make_wall:.0f} s wall, {cpu:.0f} CPU-s, "
        f"-j{jobs}); build tree {build_bytes / 1e6:.0f} MB{' (kept)' if keep_build else ' (removed)'}, "
        f"binary {record['disk_bytes']['binary'] / 1e6:.1f} MB; registered in {paths.registry}")
    return record

