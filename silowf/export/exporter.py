"""What ``silowf export`` does: find the inputs, check everything, write into a staging folder, publish it
(the package docstring of :mod:`silowf.export` says what is written)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

from silowf.errors import InputError
from silowf.export import fields as _fields
from silowf.export import h5md, outdir, particles, vtp, xdmf
from silowf.export.formats import DEFAULT_FORMATS, ExportFormat
from silowf.export.frames import select_frames
from silowf.rundir import TRAJECTORY

#: Stem of the particle outputs (``particles.xdmf``/``.h5``, ``particles.pvd`` and its folder).
PARTICLES = "particles"


@dataclass(frozen=True)
class ExportResult:
    """What :func:`export` wrote. ``files`` absolute paths in the output folder; ``frames`` the trajectory
    frames exported (indices), ``times_s`` their times (the engine timestep where a time is unknown),
    ``points`` the number of grains (points) in each; ``snapshots`` the field snapshots, per fields file.

    Units: ``times_s`` s; the files' arrays are SI.
    """

    out_dir: Path
    files: tuple[Path, ...]
    frames: tuple[int, ...]
    times_s: tuple[float, ...]
    points: tuple[int, ...]
    snapshots: dict[str, tuple[str, ...]]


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


def export(source: str | Path, out_dir: str | Path, formats: Iterable[str | ExportFormat] = DEFAULT_FORMATS,
           frames: str | None = None) -> ExportResult:
    """Export a run directory, ``trajectory.h5`` or fields ``.h5`` into ``out_dir`` (module docstring).

    ``frames`` is the ``--frames`` text (None: every frame). Bad input (no such source, not a silowf file,
    bad ``frames`` or ``formats``, an ``out_dir`` holding files silowf did not write) raises InputError or
    DumpFormatError (exit status 2) before anything is written; a failed export leaves ``out_dir`` as it was.
    """
    source, out_dir = Path(source), Path(out_dir)
    fmts = _parse_formats(formats)
    src = _sources(source)
    info = particles.inspect(src.trajectory) if src.trajectory else None
    if info is None and frames is not None:
        raise InputError(f"--frames: {source} has no trajectory (only fields); leave --frames out")
    if info is not None and info.n_frames == 0:
        raise InputError(f"export: {info.path} has no frames")
    picked = select_frames(frames, info.n_frames) if info else []
    snaps = {p.stem: _fields.read_snapshots(p) for p in src.fields}
    if PARTICLES in snaps and info is not None:
        raise InputError(f"export: a fields file named {PARTICLES}.h5 would clash with the particle outputs; "
                         "rename it")
    previous = outdir.check_output(out_dir)
    staging = outdir.staging_folder(out_dir)
    try:
        if info is not None and ExportFormat.XDMF in fmts:
            xdmf.write_particles(staging / f"{PARTICLES}.xdmf", staging / f"{PARTICLES}.h5",
                                 particles.iter_frames(info, picked), info.path.resolve())
        if info is not None and ExportFormat.VTP in fmts:
            vtp.write_particles(staging / f"{PARTICLES}.pvd", particles.iter_frames(info, picked))
        if info is not None and ExportFormat.H5MD in fmts:
            h5md.write_particles(staging / f"{PARTICLES}.h5md", info, picked)
        for stem, snapshots in snaps.items():
            _fields.write_fields(staging / f"{stem}.pvd", snapshots)
        manifest = outdir.publish(staging, out_dir, previous, source.resolve())
    except BaseException:
        outdir.discard(staging)
        raise
    points = particles.present_counts(info, picked) if info else ()
    return ExportResult(out_dir=out_dir.resolve(), files=tuple(out_dir.resolve() / f for f in manifest.files),
                        frames=tuple(picked), times_s=tuple(particles.time_values(info, picked)) if info else (),
                        points=points, snapshots={k: tuple(s.name for s in v) for k, v in snaps.items()})
