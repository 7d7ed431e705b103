"""What ``silowf export`` does: find the inputs, check everything, write into a staging folder, publish it
(the package docstring of :mod:`silowf.export` says what is written)."""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator, Sequence

import h5py
import numpy as np

from silowf.errors import InputError
from silowf.export import fields as _fields
from silowf.export import h5md, outdir, particles, vtp, xdmf
from silowf.export.formats import DEFAULT_FORMATS, ExportFormat
from silowf.export.frames import select_frames
from silowf.io.foreign import DumpOptions
from silowf.io.frame_progress import CountProgress, FrameProgress
from silowf.io.trajectory import convert_dumps
from silowf.rundir import TRAJECTORY

PathLike = str | os.PathLike

#: Stem of the particle outputs (``particles.xdmf``/``.h5``, ``particles.pvd`` and its folder).
PARTICLES = "particles"
#: The progress lines' prefixes: an export of silowf files only writes; one of dumps reads them first (each
#: line's ETA is that of its own stage).
WRITE_VERB = "export"
READ_VERB = "export [1/2 read dumps]"
DUMP_WRITE_VERB = "export [2/2 write]"


@dataclass(frozen=True)
class ExportResult:
    """What :func:`export` wrote. ``files`` absolute paths in the output folder; ``frames`` the trajectory
    frames exported (indices), ``times_s`` their times (the engine timestep where a time is unknown),
    ``points`` the number of grains (points) in each; ``snapshots`` the field snapshots, per fields file;
    ``timed`` False where some exported frame had no time (its engine timestep stands in: dumps without
    ``ITEM: TIME`` read without ``--dt``).

    Units: ``times_s`` s; the files' arrays are SI.
    """

    out_dir: Path
    files: tuple[Path, ...]
    frames: tuple[int, ...]
    times_s: tuple[float, ...]
    points: tuple[int, ...]
    snapshots: dict[str, tuple[str, ...]]
    timed: bool = True


@dataclass(frozen=True)
class _Sources:
    trajectory: Path | None
    fields: tuple[Path, ...]


def _sources(source: Path) -> _Sources:
    if source.is_dir():
        traj = source / TRAJECTORY
        found = tuple(p for p in sorted(source.glob("*.h5")) if p.is_file() and _fields.is_fields_file(p))
        if not traj.is_file() and not found:
            raise InputError(f"export: {source} has no {TRAJECTORY} and no fields file; run 'silowf parse "
                             f"{source}' (particles) or 'silowf fields {source}' (fields) first")
        return _Sources(traj if traj.is_file() else None, found)
    if not source.is_file():
        raise InputError(f"export: {source}: no such run directory or file (give RUN_DIR, a trajectory.h5 "
                         "or a fields .h5)")
    if _fields.is_fields_file(source):
        return _Sources(None, (source,))
    return _Sources(source, ())


def _parse_formats(formats: Iterable[str | ExportFormat]) -> tuple[ExportFormat, ...]:
    out = []
    for f in formats:
        try:
            out.append(ExportFormat(f))
        except ValueError:
            raise InputError(f"--format {f!r}: allowed: {', '.join(x.value for x in ExportFormat)}") from None
    if not out:
        raise InputError(f"--format: give at least one of {', '.join(x.value for x in ExportFormat)}")
    return tuple(dict.fromkeys(out))


def dump_sources(sources: Sequence[PathLike]) -> list[Path] | None:
    """The dump files among ``sources``, or None for one silowf input (a folder or an HDF5 file); InputError
    naming a path that does not exist or mixes the two kinds."""
    sources = [Path(p) for p in sources]
    for p in sources:
        if not os.path.lexists(p):
            raise InputError(f"export: {p}: no such run directory or file (give RUN_DIR, a trajectory.h5, a "
                             "fields .h5 or dump files)")
    if len(sources) == 1 and (sources[0].is_dir() or h5py.is_hdf5(sources[0])):
        return None
    for p in sources:
        if p.is_dir() or not p.is_file():
            raise InputError(f"export: {p}: {'a directory' if p.is_dir() else 'not a regular file'} among dump "
                             "files (give a run directory alone, or dump files only)")
        if h5py.is_hdf5(p):
            raise InputError(f"export: {p}: an HDF5 file among dump files (give a trajectory or fields .h5 "
                             "alone, or dump files only)")
    return sources


def export(source: PathLike | Sequence[PathLike], out_dir: PathLike,
           formats: Iterable[str | ExportFormat] = DEFAULT_FORMATS, frames: str | None = None, *,
           options: DumpOptions | None = None) -> ExportResult:
    """Export a run directory, ``trajectory.h5``, fields ``.h5`` or dump files into ``out_dir`` (module
    docstring).

    ``source`` one path or several: a run directory or silowf HDF5 file alone, or LIGGGHTS/LAMMPS dumps that
    silowf did not write (any grain dumps ``silowf parse`` reads: per-rank files, a multisphere ``bodies``
    dump with its atom dump), read with ``options`` (``--dt``, ``--density``, ``--convert-units``;
    :class:`~silowf.io.foreign.DumpOptions`) into a temporary trajectory beside ``out_dir`` that is removed
    afterwards. Contact dumps among them are not read: the particle formats hold no contacts (their stresses
    are exported as fields: ``silowf fields DUMP… --contacts …``, then the fields file). ``frames`` is the
    ``--frames`` text (None: every frame). Bad input (no such source, not a silowf file or a dump, bad ``frames`` or
    ``formats``, an ``out_dir`` holding files silowf did not write) raises InputError or DumpFormatError
    (exit status 2) before anything is written into ``out_dir``; a failed export leaves it as it was.
    Progress lines on stderr for long exports (:mod:`silowf.io.frame_progress`).
    """
    sources = [Path(source)] if isinstance(source, (str, os.PathLike)) else [Path(p) for p in source]
    if not sources:
        raise InputError("export: give a run directory, a trajectory.h5, a fields .h5 or dump files")
    out_dir = Path(out_dir)
    fmts = _parse_formats(formats)
    dumps = dump_sources(sources)
    if dumps is None:
        if options is not None:
            raise InputError(f"export: dump options apply to dump files, not to {sources[0]} (a silowf file "
                             "already holds SI masses and times)")
        return _export(_sources(sources[0]), out_dir, fmts, frames, str(sources[0].resolve()), WRITE_VERB)
    if options is not None and (options.pair_local is not None or options.local_columns is not None):
        raise InputError("export: the contacts' column names (pair_local, local_columns) do not apply: the "
                         "particle formats hold no contacts (export their fields: 'silowf fields DUMP… --contacts "
                         "…', then 'silowf export' of the fields file)")
    outdir.check_output(out_dir)  # refused before the dumps are read
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f".{out_dir.name}.", suffix=".dumps-tmp", dir=out_dir.parent) as tmp:
        traj = convert_dumps(dumps, Path(tmp) / TRAJECTORY, contacts=False, options=options,
                             on_frame=FrameProgress(READ_VERB, dumps))
        named = ", ".join(str(p.resolve()) for p in dumps)
        return _export(_Sources(traj, ()), out_dir, fmts, frames, named, DUMP_WRITE_VERB, particles_from=named)


def _ticking(items: Iterable, progress: CountProgress) -> Iterator:
    """``items``, stepping ``progress`` once each has been written (when the writer asks for the next one), so
    that its rate and ETA count finished items only."""
    for item in items:
        yield item
        progress.step()


def _export(src: _Sources, out_dir: Path, fmts: tuple[ExportFormat, ...], frames: str | None, source: str,
            verb: str, particles_from: str | None = None) -> ExportResult:
    """Write what ``src`` holds into ``out_dir``; ``source`` names the input in messages and the manifest,
    ``particles_from`` the particles' origin in ``particles.h5`` (None: the trajectory file itself)."""
    info = particles.inspect(src.trajectory) if src.trajectory else None
    if info is None and frames is not None:
        raise InputError(f"--frames: {source} has no trajectory (only fields); leave --frames out")
    if info is not None and info.n_frames == 0:
        raise InputError(f"export: {source} has no frames")
    picked = select_frames(frames, info.n_frames) if info else []
    snaps = {p.stem: _fields.read_snapshots(p) for p in src.fields}
    if PARTICLES in snaps and info is not None:
        raise InputError(f"export: a fields file named {PARTICLES}.h5 would clash with the particle outputs; "
                         "rename it")
    previous = outdir.check_output(out_dir)
    staging = outdir.staging_folder(out_dir)
    # one item per frame and particle format, and per field snapshot, stepped when written; the ETA is that of
    # this writing stage (reading dumps before it has its own lines)
    progress = CountProgress(verb, "frame", len(picked) * len(fmts) * (info is not None)
                             + sum(len(v) for v in snaps.values()))
    try:
        if info is not None and ExportFormat.XDMF in fmts:
            xdmf.write_particles(staging / f"{PARTICLES}.xdmf", staging / f"{PARTICLES}.h5",
                                 _ticking(particles.iter_frames(info, picked), progress),
                                 particles_from or str(info.path.resolve()))
        if info is not None and ExportFormat.VTP in fmts:
            vtp.write_particles(staging / f"{PARTICLES}.pvd", _ticking(particles.iter_frames(info, picked), progress))
        if info is not None and ExportFormat.H5MD in fmts:
            h5md.write_particles(staging / f"{PARTICLES}.h5md", info, picked, on_frame=progress.step)
        for stem, snapshots in snaps.items():
            _fields.write_fields(staging / f"{stem}.pvd", _ticking(snapshots, progress))
        manifest = outdir.publish(staging, out_dir, previous, source)
    except BaseException:
        outdir.discard(staging)
        raise
    points = particles.present_counts(info, picked) if info else ()
    return ExportResult(out_dir=out_dir.resolve(), files=tuple(out_dir.resolve() / f for f in manifest.files),
                        frames=tuple(picked), times_s=tuple(particles.time_values(info, picked)) if info else (),
                        points=points, snapshots={k: tuple(s.name for s in v) for k, v in snaps.items()},
                        timed=info is None or bool(np.isfinite(info.times_s[picked]).all()))
