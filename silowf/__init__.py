"""silowf: reproducible DEM studies of silo discharge (SI units throughout).

The Python API (``docs/api.md``): load a scene, run it, parse engine dumps, read the trajectory, compute the
coarse-grained fields, open them as an xarray Dataset, export particles and fields for ParaView and OVITO.
Each function does what the command for the same job does (``silowf run``, ``parse``, ``fields``, ``export``);
bad input raises :class:`silowf.errors.InputError` (or ``DumpFormatError``) before anything is written.
The modules behind them are imported on first use, so ``import silowf`` stays light.
"""

from __future__ import annotations

__version__ = "0.1.0"

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Mapping, Sequence

if TYPE_CHECKING:  # pragma: no cover - names for the annotations only
    import xarray

    from silowf.export import ExportResult
    from silowf.io.foreign import DumpOptions
    from silowf.io.trajectory import Trajectory
    from silowf.run_handle import Run
    from silowf.scene import Scene

__all__ = ["ExportFormat", "ExportResult", "Run", "compute_fields", "export_dumps", "export_for_paraview",
           "load_scene", "open_fields", "open_run", "parse", "read_trajectory", "run", "scene_from_dict"]

PathLike = str | os.PathLike


def load_scene(path: PathLike) -> Scene:
    """Load and validate a scene YAML file; returns the :class:`silowf.scene.Scene`.

    Units: lengths are metres, or multiples of the grain's equivalent diameter ``d*`` written as
    ``"10 d*"``, or strings with a unit (``"2.4 mm"``); density kg/m^3; times s.
    """
    from silowf.scene import load_scene as _load

    return _load(path)


def scene_from_dict(data: Mapping[str, Any]) -> Scene:
    """A validated scene from a mapping with the keys of a scene file (unspecified keys take their defaults).

    Units: as in a scene file (:func:`load_scene`): m or ``"… d*"``, kg/m^3, s.
    """
    from silowf.scene import scene_from_dict as _from_dict

    return _from_dict(dict(data))


def run(scene: Scene | PathLike, out_dir: PathLike, *, engine: str | None = None, ranks: int = 1,
        overwrite: bool = False, wall_time_limit_s: float | None = None, progress: bool = False) -> Run:
    """Run a scene (a :class:`Scene` or a scene file) into the new run directory ``out_dir``, as ``silowf run``
    does (trajectory and discharge analysis included); returns the finished run, :func:`open_run` of
    ``out_dir`` (``run.summary`` is its ``summary.json``, typed).

    ``engine`` overrides the scene's (``liggghts``, ``lammps``, ``reference``); ``ranks`` MPI ranks (threads
    for the reference engine).

    Units: ``wall_time_limit_s`` s (wall clock); the summary's keys carry their units in their names
    (``wall_time_s``, ``m_Dsilo_kg``, ``initial_flow_rate_grains_per_s``, …).
    """
    from silowf.runner import run_scene

    if isinstance(scene, (str, os.PathLike)):
        scene = load_scene(scene)
    run_scene(scene, out_dir, engine=engine, ranks=ranks, overwrite=overwrite,
              wall_time_limit_s=wall_time_limit_s, show_progress=progress)
    return open_run(out_dir)


def open_run(run_dir: PathLike) -> Run:
    """Open a run directory of ``silowf run`` or ``silowf import`` as a :class:`Run`: ``.summary`` (typed
    ``summary.json``), ``.resolved`` (None for an imported run), ``.discharge`` (DataFrame), ``.frames``
    (``trajectory.h5``, read lazily, one frame at a time), ``.fields(...)`` (xarray Dataset).

    A folder without a ``summary.json`` silowf writes is refused (InputError naming the file and the field);
    the other files are read when first asked for.

    Units: SI, in the names (``summary.wall_time_s`` s, ``discharge["discharged_mass_kg"]`` kg, the frames'
    ``position`` m and ``time_s`` s, the fields' ``units`` attributes).
    """
    from silowf.run_handle import open_run as _open

    return _open(run_dir)


def parse(source: PathLike | Sequence[PathLike], out: PathLike | None = None) -> Path:
    """Convert engine dumps into a ``trajectory.h5`` (``silowf parse``); returns its path.

    ``source`` is a run directory (writes ``RUN_DIR/trajectory.h5``; ``out`` must be None) or dump files
    (``out`` required).

    Units: the file is SI (m, s, kg, N; ``docs/formats.md``); the dumps must be SI.
    """
    from silowf.errors import InputError
    from silowf.io.trajectory import convert_dumps, convert_run

    paths = [Path(source)] if isinstance(source, (str, os.PathLike)) else [Path(p) for p in source]
    if len(paths) == 1 and paths[0].is_dir():
        if out is not None:
            raise InputError("parse: out is not used with a run directory (writes RUN_DIR/trajectory.h5)")
        return convert_run(paths[0])
    if out is None:
        raise InputError("parse: out (the .h5 file to write) is required when converting dump files")
    return convert_dumps(paths, Path(out))


def read_trajectory(path: PathLike, *, contacts: bool = True) -> Trajectory:
    """Load a ``trajectory.h5`` into memory (a :class:`silowf.io.trajectory.Trajectory`: ``tr["position"]``
    (F, N, 3), ``tr.frames["time"]``, ``tr.grains["mass"]``, ``tr.frame_contacts(f)``).

    Units: SI, each dataset's ``unit`` attribute: positions m, velocities m/s, time s, mass kg, forces N.
    """
    from silowf.io.trajectory import read_trajectory as _read

    return _read(path, contacts=contacts)


def compute_fields(run_dir: PathLike, out: PathLike | None = None, *, grid: str = "rz", width_m: float | None = None,
                   spacing_m: float | None = None, times_s: Iterable[float] | None = None,
                   kernel: str = "gaussian") -> Path:
    """Coarse-grain a run's trajectory into fields (``silowf fields``); returns the fields HDF5 path
    (default ``RUN_DIR/fields.h5``, with its XDMF, ``fields_rz.png`` and ``orifice_region.csv``).

    ``grid`` ``"rz"`` (azimuthal averages on an (r, z) grid) or ``"xyz"``; ``times_s`` snapshot times (default:
    bed heights 80/60/40/20 %).

    Units: ``width_m`` kernel width m (default L/4), ``spacing_m`` grid spacing m (default w/2), ``times_s``
    s; the fields are SI (kg/m^3, m/s, Pa; ``docs/cg.md``).
    """
    from cg.run_fields import compute_run_fields

    return compute_run_fields(run_dir, out=out, grid=grid, width=width_m, spacing=spacing_m, kernel=kernel,
                              times=None if times_s is None else list(times_s))


def open_fields(path: PathLike) -> xarray.Dataset:
    """A fields HDF5 file of :func:`compute_fields` as one CF-1.8 ``xarray.Dataset`` (snapshots stacked
    along ``time``; dims ``time, z, r`` or ``time, z, y, x``; ``cell_volume`` for integrals).

    Units: each variable's ``units`` attribute (SI, UDUNITS syntax): time s, coordinates m, density kg m-3.
    """
    from cg.netcdf import to_dataset

    return to_dataset(path)


def export_for_paraview(source: PathLike, out_dir: PathLike, formats: Iterable[str] = ("xdmf", "vtp"),
                        frames: str | None = None) -> ExportResult:
    """Export particles (and any fields file) for ParaView and OVITO (``silowf export``; ``docs/export.md``).
    (The package :mod:`silowf.export` holds the exporters: ``silowf.export.export`` is the same function.)

    ``source`` a run directory, ``trajectory.h5`` or fields ``.h5`` (dump files: :func:`export_dumps`);
    ``formats`` any of ``"xdmf"``, ``"vtp"``, ``"h5md"``;
    ``frames`` as ``--frames`` (``"0:10:2"``, ``"0,5"``; None: all).

    Units: every exported array is SI (positions, radius, length m; velocity m/s; angular velocity rad/s;
    mass kg; time values s).
    """
    from silowf.export import export as _export

    return _export(source, out_dir, formats=formats, frames=frames)


def export_dumps(dumps: PathLike | Sequence[PathLike], out_dir: PathLike, formats: Iterable[str] = ("xdmf", "vtp"),
                 frames: str | None = None, *, options: DumpOptions | None = None) -> ExportResult:
    """Export LIGGGHTS/LAMMPS dumps that silowf did not write for ParaView and OVITO (``silowf export DUMP…``;
    ``docs/export.md``), without a run directory or a ``trajectory.h5`` of one's own.

    ``dumps`` one or several grain dump files (per-rank files; a multisphere ``bodies`` dump with its atom dump
    for rods with axis and length; contact dumps among them are not read); ``options`` a
    :class:`silowf.io.DumpOptions` (``dt_s`` where the dumps have no ``ITEM: TIME``, ``density_kg_m3`` where
    they have no mass, ``convert_units`` for cgs/micro/nano dumps); ``formats`` and ``frames`` as in
    :func:`export_for_paraview`. A run directory or silowf file is refused (InputError): give
    it to :func:`export_for_paraview`.

    Units: the dumps SI (or converted); ``options.dt_s`` s, ``options.density_kg_m3`` kg/m^3; every exported
    array SI (positions m, velocity m/s, mass kg; time values s, or the engine timestep where a frame has no time).
    """
    from silowf.errors import InputError
    from silowf.export.exporter import dump_sources, export

    paths = [dumps] if isinstance(dumps, (str, os.PathLike)) else list(dumps)
    if paths and dump_sources(paths) is None:
        raise InputError(f"export_dumps: {paths[0]} is a run directory or silowf HDF5 file, not a dump; give it "
                         "to export_for_paraview")
    return export(paths, out_dir, formats=formats, frames=frames, options=options)


def __getattr__(name: str):
    """``ExportFormat`` and ``ExportResult`` from :mod:`silowf.export`, ``Run`` from :mod:`silowf.run_handle`,
    imported on first use."""
    if name in ("ExportFormat", "ExportResult"):
        import silowf.export

        return getattr(silowf.export, name)
    if name == "Run":
        from silowf.run_handle import Run

        return Run
    raise AttributeError(f"module 'silowf' has no attribute {name!r}")
