"""The ``-o`` folder of ``silowf export``: what may be written there, and how an export replaces an earlier one.

An export goes into a folder that is absent, empty, or holds an earlier export: its manifest
(:data:`silowf.rundir.EXPORT_MANIFEST`, :class:`ExportManifest`) and only the files that manifest lists
(regular files, no symbolic links). Anything else there is a file silowf did not write: the export is
refused (InputError, exit status 2) before anything is written, naming those entries. Everything is
first written into a staging folder beside ``-o``; only a complete export replaces the earlier one's files
(which are removed, so no stale frame stays behind), and the manifest is written last.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from silowf import __version__, atomic
from silowf.errors import InputError
from silowf.rundir import EXPORT_MANIFEST

_MANIFEST_MAX_BYTES = 16 << 20


@dataclass(frozen=True)
class ExportManifest:
    """What an export wrote into its folder: ``files`` relative POSIX paths; ``source`` the input path."""

    kind: str
    silowf_version: str
    created_unix: float
    source: str
    files: tuple[str, ...]

    def to_json(self) -> dict[str, Any]:
        return {**dataclasses.asdict(self), "files": list(self.files)}

    @classmethod
    def from_json(cls, data: Any) -> "ExportManifest":
        """Raises ValueError unless ``data`` is a manifest's content."""
        if not isinstance(data, dict) or set(data) != {f.name for f in dataclasses.fields(cls)}:
            raise ValueError("unexpected keys")
        files = data["files"]
        if data["kind"] != "export" or not isinstance(files, list) or not all(
                isinstance(f, str) and f and not f.startswith("/") and ".." not in f.split("/") for f in files):
            raise ValueError("unexpected values")
        return cls("export", str(data["silowf_version"]), float(data["created_unix"]), str(data["source"]),
                   tuple(files))


def _read_manifest(folder: Path) -> ExportManifest | None:
    path = folder / EXPORT_MANIFEST
    if not os.path.lexists(path):
        return None
    try:
        if path.is_symlink() or not path.is_file() or path.stat().st_size > _MANIFEST_MAX_BYTES:
            raise ValueError("not a regular file")
        return ExportManifest.from_json(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, ValueError) as e:
        raise InputError(f"-o {folder}: {EXPORT_MANIFEST} is not a manifest silowf export wrote ({e}); nothing "
                         "written: choose another -o") from None


def _entries(folder: Path) -> tuple[list[str], list[str], list[str]]:
    """(files, folders, symbolic links and special files) below ``folder``, as relative POSIX paths."""
    files, folders, odd = [], [], []
    for root, dirs, names in os.walk(folder):
        rel = Path(root).relative_to(folder)
        for d in list(dirs):
            p = Path(root) / d
            if p.is_symlink():
                odd.append((rel / d).as_posix())
                dirs.remove(d)
            else:
                folders.append((rel / d).as_posix())
        for n in names:
            p = Path(root) / n
            (files if p.is_file() and not p.is_symlink() else odd).append((rel / n).as_posix())
    return files, folders, odd


def check_output(folder: Path) -> ExportManifest | None:
    """InputError unless ``folder`` may receive an export (module docstring); the earlier export's
    manifest, or None for an absent or empty folder. Nothing is touched."""
    if folder.is_symlink():
        raise InputError(f"-o {folder}: is a symbolic link; give the folder it points to, or another -o")
    if folder.exists() and not folder.is_dir():
        raise InputError(f"-o {folder}: exists and is not a directory")
    if not folder.exists():
        here = folder
        while not here.exists():
            here = here.parent
        if not (here.is_dir() and os.access(here, os.W_OK | os.X_OK)):
            raise InputError(f"-o {folder}: cannot create it ({here} is not a folder you can write); choose another -o")
        return None
    try:
        files, folders, odd = _entries(folder)
    except PermissionError:
        raise InputError(f"-o {folder}: cannot read the folder (permission denied); choose another -o") from None
    if not (files or folders or odd):
        if not os.access(folder, os.W_OK | os.X_OK):
            raise InputError(f"-o {folder}: not a folder you can write; choose another -o")
        return None
    manifest = _read_manifest(folder)
    if manifest is None:
        raise InputError(f"-o {folder}: not empty and not a folder silowf export wrote (no {EXPORT_MANIFEST}); "
                         "nothing written: choose an empty or new folder")
    ours = set(manifest.files) | {EXPORT_MANIFEST}
    parents = {p.as_posix() for f in manifest.files for p in Path(f).parents if p != Path(".")}
    foreign = ([f"{x} (symbolic link or special file)" for x in odd] + [f for f in files if f not in ours]
               + [f"{d}/" for d in folders if d not in parents])
    if foreign:
        more = f" and {len(foreign) - 5} more" if len(foreign) > 5 else ""
        raise InputError(f"-o {folder}: holds files silowf export did not write: {', '.join(sorted(foreign)[:5])}"
                         f"{more}; nothing written: move them away or choose another -o")
    return manifest


def staging_folder(folder: Path) -> Path:
    """A new empty folder beside ``folder`` to write the export into (its parents are created)."""
    folder.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".export-tmp", dir=folder.parent))
    umask = os.umask(0)
    os.umask(umask)
    staging.chmod(0o777 & ~umask)  # mkdtemp makes it 0700; it becomes the -o folder when that is new
    return staging


def discard(staging: Path) -> None:
    """Remove a staging folder this export made (after a failure)."""
    shutil.rmtree(staging, ignore_errors=True)


def publish(staging: Path, folder: Path, previous: ExportManifest | None, source: Path) -> ExportManifest:
    """Move the staged files into ``folder`` (replacing ``previous``'s files) and write its manifest."""
    new = sorted(p.relative_to(staging).as_posix() for p in staging.rglob("*") if p.is_file())
    manifest = ExportManifest("export", __version__, time.time(), str(source), tuple(new))
    if previous is None and not folder.exists():
        atomic.write_json(staging / EXPORT_MANIFEST, manifest.to_json())
        os.rename(staging, folder)
        return manifest
    old = previous.files if previous else ()
    # while files move, the manifest lists both sets: an interrupted publish leaves nothing foreign behind
    both = dataclasses.replace(manifest, files=tuple(sorted(set(old) | set(new))))
    atomic.write_json(folder / EXPORT_MANIFEST, both.to_json())
    for rel in old:
        if (folder / rel).is_file() and rel not in new:
            (folder / rel).unlink()
    for rel in new:
        (folder / rel).parent.mkdir(parents=True, exist_ok=True)
        os.replace(staging / rel, folder / rel)
    for rel in sorted({p for f in old for p in Path(f).parents if p != Path(".")}, key=lambda p: -len(p.parts)):
        if (folder / rel).is_dir() and not any((folder / rel).iterdir()):
            (folder / rel).rmdir()
    atomic.write_json(folder / EXPORT_MANIFEST, manifest.to_json())
    discard(staging)
    return manifest
