"""A run directory as one object for a notebook: :class:`Run`, made by :func:`open_run` (and ``silowf.run``).

A :class:`Run` reads each file of the directory when it is first asked for, with the readers that own it:
``summary.json`` (:func:`silowf.rundir.load_summary`, read and checked when the run is opened),
``scene.resolved.json`` (:func:`silowf.resolved.load_resolved`), ``discharge.csv``
(:func:`silowf.discharge.read_discharge_csv`), ``trajectory.h5`` (:class:`silowf.io.frames.TrajectoryFrames`,
frame by frame) and ``fields.h5`` (``silowf.compute_fields`` / ``silowf.open_fields``).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Iterable

import numpy as np

from silowf.errors import InputError
from silowf.rundir import DISCHARGE_CSV, FIELDS_H5, RESOLVED_NAME, TRAJECTORY, RunSummary, load_summary

if TYPE_CHECKING:  # pragma: no cover - names for the annotations only
    import pandas
    import xarray

    from silowf.io.frames import TrajectoryFrames
    from silowf.resolved import ResolvedRecord

__all__ = ["FieldsRequest", "Run", "open_run"]

#: the snapshots ``silowf fields`` makes without ``times``: where the bed falls to 80/60/40/20 % of its height
_BED_SNAPSHOTS = frozenset({"bed_80pct", "bed_60pct", "bed_40pct", "bed_20pct"})


@dataclass(frozen=True)
class FieldsRequest:
    """The arguments of a coarse-graining (those of ``silowf.compute_fields``), and whether a fields file was
    made with them (:meth:`made`).

    Units: ``width_m``, ``spacing_m`` m (None: the defaults L/4 and w/2); ``times_s`` s, each a time or a
    (t0, t1) window (None: the bed-height snapshots).
    """

    grid: str = "rz"
    width_m: float | None = None
    spacing_m: float | None = None
    times_s: tuple[float | tuple[float, float], ...] | None = None
    kernel: str = "gaussian"

    def made(self, ds: xarray.Dataset, frame_times_s: np.ndarray) -> bool:
        """True if the fields ``ds`` (``silowf.open_fields``) record exactly these arguments: grid, kernel,
        width and its rule, the grid spacing (exact: ``from_spacing`` keeps it) and the snapshots (an instant
        at the frame nearest each time of ``frame_times_s`` [s], a window as given)."""
        a = ds.attrs
        if a.get("grid") != self.grid or a.get("kernel") != self.kernel or "width_m" not in a:
            return False
        width, rule = float(a["width_m"]), str(a.get("width_rule", ""))
        if self.width_m is None:
            width_ok = rule.startswith("L/4")
        else:
            width_ok = rule == "user" and _same(width, self.width_m)
        if not width_ok:
            return False
        z_lower = float(a["z_lower_m"] if self.grid == "rz" else a["lower_m"][2])
        spacing = 2.0 * (float(ds["z"][0]) - z_lower)  # cell-centred nodes: z_0 = z_lower + h/2
        if not _same(spacing, self.spacing_m if self.spacing_m is not None else width / 2.0):
            return False
        names = [str(s) for s in ds["snapshot"].values]
        if self.times_s is None:
            return set(names) == _BED_SNAPSHOTS
        wanted = sorted(self._snapshot(t, frame_times_s) for t in self.times_s)
        got = sorted((n.split("_")[0], float(t0), float(t1)) for n, (t0, t1) in zip(names, ds["time_bnds"].values))
        return len(wanted) == len(got) and all(w[0] == g[0] and _same(w[1], g[1]) and _same(w[2], g[2])
                                               for w, g in zip(wanted, got))

    @staticmethod
    def _snapshot(t: float | tuple[float, float], frame_times_s: np.ndarray) -> tuple[str, float, float]:
        """(kind, t0 [s], t1 [s]) of the snapshot asked for by ``t``: ``"t"`` at the nearest frame, or ``"avg"``."""
        v = np.atleast_1d(np.asarray(t, dtype=float))
        if v.size == 2:
            return "avg", float(v[0]), float(v[1])
        if frame_times_s.size == 0 or not np.all(np.isfinite(frame_times_s)):
            return "t", math.nan, math.nan
        tf = float(frame_times_s[int(np.argmin(np.abs(frame_times_s - float(v[0]))))])
        return "t", tf, tf


def _same(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=0.0)


@dataclass(frozen=True, repr=False, eq=False)
class Run:
    """A run directory of ``silowf run`` or ``silowf import`` (:func:`open_run`, ``silowf.run``).

    ``summary`` the typed ``summary.json`` (:class:`silowf.rundir.RunSummary`; every key of the file in
    ``summary.data``), as read when the run was opened; ``resolved`` the resolved scene
    (:class:`silowf.resolved.ResolvedRecord`), None for an imported run, whose record is partial;
    ``discharge`` the ``discharge.csv`` table; ``frames`` the trajectory, read frame by frame;
    :meth:`fields` the coarse-grained fields. Each file is read when first asked for; one that is missing or
    not what silowf writes raises :class:`~silowf.errors.InputError` (or ``DumpFormatError``) naming it.

    Units: SI throughout, in the names: ``summary.wall_time_s`` s, ``summary.data["m_Dsilo_kg"]`` kg; the
    discharge table's columns (``time_s`` s, ``discharged_mass_kg`` kg, ``flow_rate_grains_per_s``, …); the
    frames' positions m and times s; the fields' ``units`` attributes (kg m-3, m s-1, Pa).
    """

    path: Path
    summary: RunSummary

    @property
    def imported(self) -> bool:
        """True for a run directory made by ``silowf import`` from dumps silowf did not write."""
        return self.summary.data.get("source") == "import"

    @cached_property
    def resolved(self) -> ResolvedRecord | None:
        """The run's ``scene.resolved.json`` typed; None for an imported run (its record is partial: the silo
        given to ``silowf import`` and the grains' size, read by :func:`silowf.resolved.load_run_meta`)."""
        if self.imported:
            return None
        from silowf.resolved import load_resolved

        return load_resolved(self.path / RESOLVED_NAME)

    @property
    def discharge(self) -> pandas.DataFrame:
        """``discharge.csv`` as a DataFrame (read at each access), its columns named with their units as in the
        file (``time_s``, ``discharged_mass_kg``, ``flow_rate_grains_per_s``, ``basal_force_N``, …)."""
        from silowf.discharge import read_discharge_csv

        path = self.path / DISCHARGE_CSV
        try:
            return read_discharge_csv(path)
        except FileNotFoundError:
            raise InputError(f"{path}: no such file (the run has no 'discharge' measurement, or did not "
                             "finish)") from None

    @cached_property
    def frames(self) -> TrajectoryFrames:
        """The run's ``trajectory.h5``, opened on first access and read one frame at a time
        (:class:`silowf.io.frames.TrajectoryFrames`: ``len``, ``frames[k]``, iteration, ``times_s``)."""
        path = self.path / TRAJECTORY
        if not path.is_file():
            raise InputError(f"{path}: no such file (convert the run's dumps first: silowf parse {self.path})")
        from silowf.io.frames import TrajectoryFrames

        return TrajectoryFrames(path)

    def fields(self, grid: str = "rz", *, width_m: float | None = None, spacing_m: float | None = None,
               times_s: Iterable[float | tuple[float, float]] | None = None, kernel: str = "gaussian",
               recompute: bool = False) -> xarray.Dataset:
        """The run's coarse-grained fields as an ``xarray.Dataset`` (``silowf.open_fields`` of
        ``RUN_DIR/fields.h5``), computed by ``silowf.compute_fields`` with these arguments (see there).

        An existing ``fields.h5`` newer than ``trajectory.h5`` is opened, not recomputed, when what it records
        (:meth:`FieldsRequest.made`: grid, kernel, width, spacing, snapshot times) matches the arguments;
        otherwise, or with ``recompute``, it is computed again and replaces the old ``fields.h5`` (with its
        ``fields.xdmf``, ``fields_rz.png`` and ``orifice_region.csv``).

        Units: ``width_m`` kernel width m (default L/4), ``spacing_m`` grid spacing m (default w/2),
        ``times_s`` s (times or (t0, t1) windows; default the bed heights 80/60/40/20 %); the fields SI.
        """
        from silowf import compute_fields, open_fields

        times = None if times_s is None else tuple(t if np.ndim(t) == 0 else tuple(t) for t in times_s)
        request = FieldsRequest(grid, width_m, spacing_m, times, kernel)
        h5, trajectory = self.path / FIELDS_H5, self.path / TRAJECTORY
        if not recompute and h5.is_file() and trajectory.is_file() \
                and h5.stat().st_mtime_ns >= trajectory.stat().st_mtime_ns:
            try:
                ds = open_fields(h5)
            except (OSError, KeyError, ValueError):
                ds = None  # not a fields file this silowf reads: computed again below
            if ds is not None and request.made(ds, self.frames.times_s):
                return ds
        out = compute_fields(self.path, grid=grid, width_m=width_m, spacing_m=spacing_m,
                             times_s=None if times is None else list(times), kernel=kernel)
        return open_fields(out)

    def close(self) -> None:
        """Close the trajectory if :attr:`frames` opened it."""
        frames = self.__dict__.pop("frames", None)
        if frames is not None:
            frames.close()

    def __enter__(self) -> Run:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        s = self.summary
        what = "imported" if self.imported else f"engine={s.engine!r}, scene={s.scene_name!r}"
        files = [n for n in (DISCHARGE_CSV, TRAJECTORY, FIELDS_H5) if (self.path / n).is_file()]
        return (f"Run({str(self.path)!r}, {s.status.value}, {what}, grains={s.n_grains_inserted}, "
                f"files={files})")


def open_run(run_dir: str | os.PathLike) -> Run:
    """Open a run directory of ``silowf run`` or ``silowf import``; its ``summary.json`` is read and checked
    now (InputError naming the file and the field if it is missing or not a summary silowf writes), the other
    files when first asked for."""
    d = Path(run_dir)
    if not d.is_dir():
        raise InputError(f"{d}: not a folder (expected a run directory of 'silowf run' or 'silowf import')")
    return Run(d, load_summary(d))
