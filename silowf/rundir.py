"""A run directory's layout and its marker: what silowf writes there, and what ``--overwrite`` may remove.

Every folder ``silowf run`` or ``silowf render`` writes into is claimed first (:func:`claim`): it must
be absent or empty, and silowf writes the marker ``.silowf-run.json`` (:class:`RunMarker`: kind, scene
hash, silowf version, creation time) before anything else. ``--overwrite`` then empties a folder only if

- it holds a marker silowf wrote (a folder without one is never silowf's, even with a ``summary.json``),
- every entry is a name of :data:`LAYOUT` (top-level files, and known files in ``dumps/``, ``meshes/``,
  ``plots/``, ``raw/``), a regular file or folder — never a symbolic link, which is not followed either,
- no live process is running it (:func:`effective_status`);

otherwise nothing is removed and the refusal names the foreign entries. This module spells every file
name of the layout; the engines, the runner and the renderer import them from here.
"""

from __future__ import annotations

import dataclasses
import enum
import errno
import json
import math
import os
import platform
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from . import __version__, atomic
from .errors import InputError
from .jsonfile import read_object

MARKER = ".silowf-run.json"
SUMMARY = "summary.json"
SCENE_COPY = "scene.yaml"
RESOLVED_NAME = "scene.resolved.json"
DECK_NAME = "in.silo"
ENGINE_LOG = "engine.log"
LIGGGHTS_LOG = "log.liggghts"
DISCHARGE_CSV = "discharge.csv"
TRAJECTORY = "trajectory.h5"
#: The manifest ``silowf export`` writes into its -o folder: the files it wrote there (JSON), which a later
#: export into the same folder may replace (and nothing else).
EXPORT_MANIFEST = ".silowf-export.json"
DUMP_DIR = "dumps"
MESH_DIR = "meshes"
PLOT_DIR = "plots"
LAMMPS_RAW_DIR = "raw"
#: Dump files of every engine (``dumps/``), by role.
DUMP_FILES = {"timeseries": "timeseries.txt", "grains": "grains.dump", "bodies": "bodies.dump",
              "contacts": "contacts.dump", "wall_contacts": "wall_contacts.dump"}
COLUMNS_NAME = "columns.json"
#: The silo meshes (``meshes/``), by role.
MESH_FILES = {"plate": "plate.stl", "plug": "plug.stl", "counter": "counter.stl"}
#: The LAMMPS engine's own files: its log, the child's plan, the rod molecule, the rigid-body file.
LAMMPS_LOG = "log.lammps"
LAMMPS_PLAN = "lammps_plan.json"
LAMMPS_MOLECULE = "rod.mol"
LAMMPS_RIGID_FILE = "rigid_bodies.txt"
#: The LAMMPS engine's raw dumps (``raw/``), by role, converted into :data:`DUMP_FILES` when it has run.
LAMMPS_RAW_FILES = {"atoms": "atoms.dump", "contacts": "contacts.dump", "bodies": "bodies.dump"}
#: What ``silowf fields`` adds to a finished run: the fields (HDF5 + XDMF sidecar), their (r, z) figure and
#: the orifice-region table; ``silowf validate`` writes the time-averaged fields under ``FIELDS_AVG``.
FIELDS_H5 = "fields.h5"
FIELDS_XDMF = "fields.xdmf"
FIELDS_AVG_H5 = "fields_avg.h5"
FIELDS_AVG_XDMF = "fields_avg.xdmf"
FIELDS_PLOT = "fields_rz.png"
ORIFICE_CSV = "orifice_region.csv"
#: What ``silowf bench accuracy`` adds to a finished run: the engine child's rusage, the force error, and
#: the orifice-region CG values per kernel and width (:func:`accuracy_cg_name`).
ACCURACY_RUSAGE = "accuracy_rusage.json"
ACCURACY_FORCE = "accuracy_force.json"
#: Top-level files besides the runner's: the engines' logs and inputs, and what ``silowf fields`` and
#: ``silowf bench accuracy`` add to a finished run.
OTHER_FILES = (LIGGGHTS_LOG, LAMMPS_LOG, LAMMPS_PLAN, LAMMPS_MOLECULE, LAMMPS_RIGID_FILE, FIELDS_H5, FIELDS_XDMF,
               FIELDS_AVG_H5, FIELDS_AVG_XDMF, FIELDS_PLOT, ORIFICE_CSV, ACCURACY_RUSAGE, ACCURACY_FORCE)
#: Bytes the first summary takes on disk, so that the final one can be written in place on a full disk.
SUMMARY_RESERVE_BYTES = 8192


@dataclass(frozen=True)
class Folder:
    """A folder of the layout: the file names silowf writes there, and file suffixes it may name freely."""

    files: frozenset[str]
    suffixes: tuple[str, ...] = ()

    def allows(self, name: str) -> bool:
        return name in self.files or name.endswith(self.suffixes)


@dataclass(frozen=True)
class Layout:
    """Every name silowf writes in a run or deck directory."""

    files: frozenset[str]
    folders: dict[str, Folder]


LAYOUT = Layout(
    files=frozenset({MARKER, SUMMARY, SCENE_COPY, RESOLVED_NAME, DECK_NAME, ENGINE_LOG, DISCHARGE_CSV,
                     TRAJECTORY, *OTHER_FILES}),
    folders={DUMP_DIR: Folder(frozenset({*DUMP_FILES.values(), COLUMNS_NAME})),
             MESH_DIR: Folder(frozenset(MESH_FILES.values())),
             PLOT_DIR: Folder(frozenset(), suffixes=(".png", ".csv")),  # silowf report: <label>_vs_mass.png, …
             LAMMPS_RAW_DIR: Folder(frozenset(LAMMPS_RAW_FILES.values()))})
#: What a finished run directory holds: paths relative to it, each a tuple of alternatives (one of them must
#: be a file). ``None``: every run; otherwise per measurement of the scene's ``measure`` (rods write
#: ``bodies.dump``, superquadric rods ``bodies.dump`` only).
RUN_OUTPUTS: dict[str | None, tuple[tuple[str, ...], ...]] = {
    None: ((SUMMARY,), (RESOLVED_NAME,)),
    "discharge": ((DISCHARGE_CSV,),),
    "basal_force": ((DISCHARGE_CSV,),),
    "grains": ((TRAJECTORY,), (f"{DUMP_DIR}/{DUMP_FILES['grains']}", f"{DUMP_DIR}/{DUMP_FILES['bodies']}")),
    "contacts": ((TRAJECTORY,), (f"{DUMP_DIR}/{DUMP_FILES['contacts']}",)),
    "wall_contacts": ((TRAJECTORY,), (f"{DUMP_DIR}/{DUMP_FILES['wall_contacts']}",)),
}
#: Files an engine silowf started writes into the run directory under names of its own: LIGGGHTS writes
#: ``restart_forced_liggghts_<pid>.data`` when it is stopped by a signal.
ENGINE_FILES = re.compile(r"^restart_forced_liggghts_\d+\.data$")
#: The accuracy study's CG cache of a run (and the fields it computes on the way, removed when done).
_ACCURACY_CG = re.compile(r"^accuracy_cg_[a-z_]+_[0-9.e+-]+\.(json|h5|xdmf)$")


def accuracy_cg_name(kernel: str, width_over_length: float, suffix: str = ".json") -> str:
    """The accuracy study's CG file of a run for this kernel and width w/L (``.json``: its cached values;
    ``.h5``/``.xdmf``: the fields computed on the way)."""
    return f"accuracy_cg_{kernel}_{width_over_length:g}{suffix}"
#: What :func:`silowf.atomic.atomic_path` leaves if the process dies between writing and renaming.
_ATOMIC_TMP = re.compile(r"^\.(?P<name>.+)\.[A-Za-z0-9_]+\.tmp$")


class RunKind(str, enum.Enum):
    """What wrote the folder: ``silowf run`` or ``silowf render``."""

    RUN = "run"
    DECK = "deck"


class RunStatus(str, enum.Enum):
    """A run's ``summary.json`` status; only FINISHED means the outputs are complete."""

    RUNNING = "running"
    FINISHED = "finished"
    FAILED = "failed"
    INTERRUPTED = "interrupted"


@dataclass(frozen=True)
class RunMarker:
    """The identity silowf writes into ``.silowf-run.json`` when it creates a folder."""

    kind: RunKind
    scene_hash: str
    silowf_version: str
    created_unix: float

    def to_json(self) -> dict[str, Any]:
        return {**dataclasses.asdict(self), "kind": self.kind.value}

    @classmethod
    def from_json(cls, data: Any) -> "RunMarker":
        """Raises ValueError unless ``data`` is a marker's content."""
        if not isinstance(data, dict) or set(data) != {f.name for f in dataclasses.fields(cls)}:
            raise ValueError("unexpected keys")
        if not (isinstance(data["scene_hash"], str) and isinstance(data["silowf_version"], str)
                and isinstance(data["created_unix"], (int, float))):
            raise ValueError("unexpected values")
        return cls(RunKind(data["kind"]), data["scene_hash"], data["silowf_version"], float(data["created_unix"]))


def read_marker(directory: Path) -> RunMarker | None:
    """The folder's marker; None if it has none; InputError if the marker is not one silowf wrote."""
    path = Path(directory) / MARKER
    if not os.path.lexists(path):
        return None
    try:
        if path.is_symlink() or not path.is_file() or path.stat().st_size > 4096:
            raise ValueError("not a small regular file")
        return RunMarker.from_json(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, ValueError) as e:
        raise InputError(f"-o {directory}: {MARKER} is not a marker silowf wrote ({e}); nothing removed: "
                         "remove the folder yourself or choose another -o") from None


def read_summary(run_dir: str | Path) -> dict[str, Any] | None:
    """The run's summary, or None if absent or unreadable."""
    try:
        s = json.loads((Path(run_dir) / SUMMARY).read_text())
    except (OSError, ValueError):
        return None
    return s if isinstance(s, dict) else None


#: The layout of ``summary.json`` this silowf writes (its key ``schema_version``; a file without it is 1).
#: 2: ``schema_version`` added; every other key as in 1 (keys are added, never renamed).
SUMMARY_SCHEMA_VERSION = 2


@dataclass(frozen=True)
class RunSummary:
    """A run's ``summary.json``, typed and checked (:meth:`from_json`), with one name per quantity.

    The file keeps its keys (a public contract: keys are added, never renamed); two quantities have two
    keys in it, read here under one name each: the opening of the orifice is ``open_time_s`` (the runner,
    from the engine) and ``t_open_s`` (the discharge analysis, the same time); the simulation's last time
    (settle + discharge, from the engine) is ``end_time_s``, while ``t_end_s`` is a different quantity, the
    time 99.5 % of the discharged mass is out (:attr:`discharge_end_s`). ``data`` is the file's whole content.
    Times in s since the start of the simulation; ``*_unix`` in s since the epoch.
    """

    path: Path
    status: RunStatus
    schema_version: int
    data: Mapping[str, Any] = dataclasses.field(repr=False)
    engine: str | None = None
    engine_version: str | None = None
    scene_name: str | None = None
    scene_hash: str | None = None
    host: str | None = None
    pid: int | None = None
    ranks: int | None = None
    started_unix: float | None = None
    wall_time_s: float | None = None
    cpu_time_s: float | None = None
    error: str | None = None
    end_reason: str | None = None
    n_grains_inserted: int | None = None
    open_time_s: float | None = None
    simulation_end_s: float | None = None
    discharge_end_s: float | None = None
    steady_interval_s: tuple[float, float] | None = None
    packing_fraction_settled: float | None = None
    initial_flow_rate_grains_per_s: float | None = None
    peak_flow_rate_grains_per_s: float | None = None

    @classmethod
    def from_json(cls, data: Any, path: str | Path) -> "RunSummary":
        """The summary in ``data`` (read from ``path``); InputError (exit 2) naming the file and the field
        that is not what silowf writes."""
        path = Path(path)
        if not isinstance(data, dict):
            raise InputError(f"{path}: not a run summary (expected a JSON object, found {type(data).__name__})")

        def bad(key: str, what: str) -> InputError:
            return InputError(f"{path}: field {key!r} must be {what} (got {data[key]!r})")

        def get(key: str, kind: type, what: str, *synonyms: str) -> Any:
            key = next((k for k in (key, *synonyms) if data.get(k) is not None), key)
            v = data.get(key)
            if v is None:
                return None
            if kind is float and isinstance(v, (int, float)) and not isinstance(v, bool):
                return float(v)
            if kind is not float and isinstance(v, kind) and not isinstance(v, bool):
                return v
            raise bad(key, what)

        try:
            status = RunStatus(data.get("status"))
        except ValueError:
            if "status" not in data:
                raise InputError(f"{path}: field 'status' is missing (allowed: "
                                 f"{', '.join(s.value for s in RunStatus)})") from None
            raise bad("status", "one of " + ", ".join(s.value for s in RunStatus)) from None
        version = get("schema_version", int, "a whole number")
        version = 1 if version is None else version
        if not 1 <= version <= SUMMARY_SCHEMA_VERSION:
            raise bad("schema_version", f"1 to {SUMMARY_SCHEMA_VERSION} (this silowf's; a newer silowf wrote it?)")
        steady = data.get("steady_interval_s")
        if steady is not None:
            if not (isinstance(steady, list) and len(steady) == 2
                    and all(x is None or (isinstance(x, (int, float)) and not isinstance(x, bool)) for x in steady)):
                raise bad("steady_interval_s", "a list [start, end] of seconds")
            steady = None if None in steady else (float(steady[0]), float(steady[1]))
        text, number, whole = (str, "a string"), (float, "a number of seconds"), (int, "a whole number")
        return cls(path=path, status=status, schema_version=version, data=data,
                   engine=get("engine", *text), engine_version=get("engine_version", *text),
                   scene_name=get("scene_name", *text), scene_hash=get("scene_hash", *text),
                   host=get("host", *text), pid=get("pid", *whole), ranks=get("ranks", *whole),
                   started_unix=get("started_unix", *number), wall_time_s=get("wall_time_s", *number),
                   cpu_time_s=get("cpu_time_s", *number), error=get("error", *text),
                   end_reason=get("end_reason", *text), n_grains_inserted=get("n_grains_inserted", *whole),
                   open_time_s=get("open_time_s", *number, "t_open_s"),
                   simulation_end_s=get("end_time_s", *number), discharge_end_s=get("t_end_s", *number),
                   steady_interval_s=steady,
                   packing_fraction_settled=get("packing_fraction_settled", float, "a number"),
                   initial_flow_rate_grains_per_s=get("initial_flow_rate_grains_per_s", float, "a number"),
                   peak_flow_rate_grains_per_s=get("peak_flow_rate_grains_per_s", float, "a number"))

    @classmethod
    def begin(cls, path: str | Path, *, engine: str, engine_version: str, scene_name: str, scene_hash: str,
              ranks: int, host: str, pid: int, started_unix: float) -> "RunSummary":
        """The summary a run writes first (status RUNNING) to ``path``, its ``summary.json``; ``started_unix``
        in s since the epoch. The keys' order is the file's."""
        return cls.from_json({"status": RunStatus.RUNNING.value, "engine": engine, "engine_version": engine_version,
                              "silowf_version": __version__, "scene_name": scene_name, "scene_hash": scene_hash,
                              "ranks": ranks, "host": host, "started_unix": started_unix, "pid": pid,
                              "schema_version": SUMMARY_SCHEMA_VERSION}, path)

    def updated(self, status: RunStatus | None = None, **values: Any) -> "RunSummary":
        """A copy with ``values`` added or replaced (made JSON-safe: NaN/inf → None, NumPy scalars → Python)
        and, if given, the new ``status``; a key already in the file keeps its place, a new one goes last."""
        data = dict(self.data)
        if status is not None:
            data["status"] = RunStatus(status).value
        data.update(json_safe(values))
        return RunSummary.from_json(data, self.path)

    def to_json(self) -> dict[str, Any]:
        """The content of ``summary.json`` (a copy of :attr:`data`)."""
        return dict(self.data)

    def steady_window(self, start_s: float, end_s: float) -> tuple[float, float]:
        """The steady interval of the discharge (s): the analysis' ``steady_interval_s`` where it found one,
        else 20 % to 90 % of the way from ``start_s`` to ``end_s``."""
        si = self.steady_interval_s
        if si is not None and si[1] > si[0]:
            return si
        return start_s + 0.2 * (end_s - start_s), end_s - 0.1 * (end_s - start_s)


def json_safe(value: Any) -> Any:
    """A JSON-safe copy of ``value``: NaN/inf → None, NumPy scalars → Python, tuples → lists."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def load_summary(run_dir: str | Path) -> RunSummary:
    """The run's summary, typed; InputError (exit 2) naming the file (and the field) if it is absent, not
    JSON or not a summary silowf writes (:meth:`RunSummary.from_json`)."""
    path = Path(run_dir) / SUMMARY
    data = read_object(path, "a run summary", "not a run directory, or the run has not started")
    return RunSummary.from_json(data, path)


def is_finished(run_dir: str | Path, measure: Iterable[str] | None = None) -> bool:
    """True only for a run whose summary says finished and that holds every output its ``measure`` (default:
    the run's own) promises (:func:`missing_outputs`)."""
    s = read_summary(run_dir)
    if not s or s.get("status") != RunStatus.FINISHED.value:
        return False
    return not missing_outputs(run_dir, measure)


def effective_status(summary: Mapping[str, Any]) -> RunStatus:
    """The run's status, with a stale 'running' (its process, on this host, is gone) read as INTERRUPTED.

    A 'running' summary from another host stays RUNNING (its process cannot be checked from here); an
    unknown status reads as INTERRUPTED (never finished).
    """
    try:
        status = RunStatus(summary.get("status"))
    except ValueError:
        return RunStatus.INTERRUPTED
    if status is not RunStatus.RUNNING or summary.get("host") != platform.node():
        return status
    pid, started = summary.get("pid"), summary.get("started_unix")
    if not isinstance(pid, int) or not isinstance(started, (int, float)):
        return status
    return status if _alive_since(pid, float(started)) else RunStatus.INTERRUPTED


def _alive_since(pid: int, since_unix: float) -> bool:
    """True if process ``pid`` exists and started no later than ``since_unix`` (s; not a reused pid)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    try:
        ticks = int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19])
        btime = next(int(ln.split()[1]) for ln in Path("/proc/stat").read_text().splitlines()
                     if ln.startswith("btime "))
    except (OSError, ValueError, IndexError, StopIteration):
        return True
    return btime + ticks / os.sysconf("SC_CLK_TCK") <= since_unix + 2.0  # btime has 1 s resolution


def missing_outputs(run_dir: str | Path, measure: Iterable[str] | None) -> list[str]:
    """The outputs of :data:`RUN_OUTPUTS` that a run with this ``measure`` should hold and lacks (each named
    by its first alternative). ``measure`` None: the run's own, from its resolved scene (every measurement
    if that cannot be read)."""
    run_dir = Path(run_dir)
    if measure is None:
        try:
            measure = json.loads((run_dir / RESOLVED_NAME).read_text())["scene"]["measure"]
        except (OSError, ValueError, KeyError, TypeError):
            measure = None
        if not isinstance(measure, list):
            measure = [k for k in RUN_OUTPUTS if k]
    wanted = dict.fromkeys(alts for key in (None, *measure) if key in RUN_OUTPUTS for alts in RUN_OUTPUTS[key])
    return [alts[0] for alts in wanted if not any((run_dir / a).is_file() for a in alts)]


def empty_for_redo(directory: str | Path) -> None:
    """Remove silowf's own files from a campaign's run directory before it is redone, as ``--overwrite``
    does (foreign entries → InputError, nothing removed). A run directory of a silowf before run markers
    (no marker, but its ``summary.json``) is accepted here: it lies in the campaign's own output root. The
    caller holds the run's lock, so no process runs it whatever its summary says."""
    for path in _doomed(Path(directory), overwrite=True, legacy=True, live_check=False):
        (os.rmdir if path.is_dir() else os.unlink)(path)


def foreign_entries(directory: Path) -> list[str]:
    """Entries of ``directory`` (relative names) that are not silowf's layout; symbolic links always are."""
    out: list[str] = []
    for top in sorted(os.scandir(directory), key=lambda e: e.name):
        if top.is_symlink():
            out.append(f"{top.name} (symbolic link)")
        elif top.is_dir(follow_symlinks=False) and top.name in LAYOUT.folders:
            folder = LAYOUT.folders[top.name]
            try:
                entries = sorted(os.scandir(top.path), key=lambda e: e.name)
            except PermissionError:
                out.append(f"{top.name}/ (unreadable)")
                continue
            for e in entries:
                if e.is_symlink():
                    out.append(f"{top.name}/{e.name} (symbolic link)")
                elif not (e.is_file(follow_symlinks=False) and (folder.allows(e.name) or _is_tmp(e.name, folder))):
                    out.append(f"{top.name}/{e.name}")
        elif not (top.is_file(follow_symlinks=False) and (_is_top_file(top.name) or _is_tmp(top.name))):
            out.append(top.name)
    return out


def _is_top_file(name: str) -> bool:
    """A top-level file of the layout: a fixed name, or one an engine or the accuracy study names freely."""
    return name in LAYOUT.files or bool(ENGINE_FILES.match(name) or _ACCURACY_CG.match(name))


def _is_tmp(name: str, folder: Folder | None = None) -> bool:
    m = _ATOMIC_TMP.match(name)
    return m is not None and (folder.allows(m["name"]) if folder else _is_top_file(m["name"]))


#: Why creating a folder or its marker may fail because of the path the user gave (exit 2, not 1).
_PATH_ERRORS = {errno.EACCES, errno.EPERM, errno.ENOTDIR, errno.EEXIST, errno.EROFS, errno.ENAMETOOLONG}


def check_claim(directory: str | Path, overwrite: bool = False) -> None:
    """Raise InputError if :func:`claim` would refuse ``directory``; nothing is touched."""
    _doomed(Path(directory), overwrite)


def claim(directory: str | Path, kind: RunKind, scene_hash: str, overwrite: bool = False) -> RunMarker:
    """Make ``directory`` a fresh silowf folder holding only its new marker; return the marker.

    An absent or empty folder is created and marked. A non-empty one needs ``overwrite`` and passes the
    checks in the module docstring, else InputError (exit 2) and nothing is touched.
    """
    d = Path(directory)
    for path in _doomed(d, overwrite):
        (os.rmdir if path.is_dir() else os.unlink)(path)
    marker = RunMarker(kind, scene_hash, __version__, time.time())
    try:
        d.mkdir(parents=True, exist_ok=True)
        atomic.write_json(d / MARKER, marker.to_json())
    except OSError as e:
        if e.errno not in _PATH_ERRORS:
            raise
        raise InputError(f"-o {d}: cannot create the folder or write in it ({e.strerror}); choose a folder "
                         "you can write") from None
    return marker


def _check_writable(d: Path) -> None:
    """InputError unless ``d`` (or, if absent, its nearest existing ancestor) is a folder this user can write."""
    here = d
    while not os.path.lexists(here) and here != here.parent:
        here = here.parent
    if not (here.is_dir() and os.access(here, os.W_OK | os.X_OK)):
        raise InputError(f"-o {d}: cannot create the folder or write in it ({here} is not a folder you can "
                         "write); choose another -o")


def _doomed(d: Path, overwrite: bool, legacy: bool = False, live_check: bool = True) -> list[Path]:
    """What claiming ``d`` removes, in removal order (files, then their folders; never the marker).
    ``legacy``: a folder without a marker but with a ``summary.json`` counts as silowf's; ``live_check``
    False: the caller knows no process runs it (a campaign's run lock)."""
    if d.is_symlink():
        raise InputError(f"-o {d}: is a symbolic link; give the folder it points to, or another -o")
    if d.exists() and not d.is_dir():
        raise InputError(f"-o {d}: exists and is not a directory")
    try:
        busy = d.is_dir() and any(d.iterdir())
    except PermissionError:
        raise InputError(f"-o {d}: cannot read the folder (permission denied); choose another -o") from None
    if not busy:
        _check_writable(d)
        return []
    if not overwrite:
        raise InputError(f"-o {d}: directory exists and is not empty; choose another or pass --overwrite")
    if read_marker(d) is None and not (legacy and (d / SUMMARY).is_file()):
        old = f" (its {SUMMARY} is from a silowf before run markers, or not silowf's)" if (d / SUMMARY).exists() else ""
        raise InputError(f"-o {d}: not a silowf run directory: it has no {MARKER}{old}; --overwrite removes "
                         "nothing there: remove it yourself or choose another -o")
    summary = read_summary(d)
    if live_check and summary is not None and effective_status(summary) is RunStatus.RUNNING:
        raise InputError(f"-o {d}: a run is in progress there (pid {summary.get('pid')} on "
                         f"{summary.get('host')}); wait for it or stop it, or choose another -o")
    foreign = foreign_entries(d)
    if foreign:
        more = f" and {len(foreign) - 5} more" if len(foreign) > 5 else ""
        raise InputError(f"-o {d}: holds files silowf did not write: {', '.join(foreign[:5])}{more}; "
                         "--overwrite removes nothing: move them away or choose another -o")
    folders = [d / name for name in LAYOUT.folders if (d / name).is_dir()]
    locked = [str(p) for p in (d, *folders) if not os.access(p, os.W_OK | os.X_OK)]
    if locked:
        raise InputError(f"-o {d}: cannot remove files in {', '.join(locked)} (read-only); nothing removed")
    inside = [Path(e.path) for f in folders for e in os.scandir(f)]
    top = [Path(e.path) for e in os.scandir(d) if e.name != MARKER and e.name not in LAYOUT.folders]
    return inside + folders + top
