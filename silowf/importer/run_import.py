"""``silowf import DUMP… -o RUN_DIR``: a run directory from dumps silowf did not write.

RUN_DIR gets the run marker (``silowf.rundir.claim``) and only names of the run-directory layout:
``trajectory.h5`` (the dumps converted), ``scene.resolved.json`` (the silo given on the command line
and the grains' size from the dumps, ``source = "import"``), ``discharge.csv`` and ``summary.json``.
So ``silowf fields RUN_DIR --grid rz`` and ``silowf report RUN_DIR`` work on it.

Discharge curve: the mass of the grains present above the orifice plane (z > ``--orifice-height``)
in each frame; discharged mass = its first value minus it.  It is smoothed and differentiated by
:func:`silowf.discharge.analyse` (the paper's Bartlett smoothing and rules).  ``m_Dsilo`` (mass of a
fill of height D_silo) = the initial mass per unit bed height × D_silo, the bed height being the 99th
percentile of the grains' z above the orifice plane; ``W_Dsilo = m_Dsilo g`` (g = 9.8 m/s², the
paper's value, ``silowf.scene.GRAVITY``).  No basal force is known (NaN columns) unless
``--timeseries FILE`` gives a ``fix print`` record (``# time_s discharged_mass_kg [basal_force_N]``,
SI), which then replaces the frames' curve (finer in time than the dump frames).
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Sequence

import numpy as np

from silowf.errors import InputError
from silowf.io.foreign import DumpOptions
from silowf.io.frame_progress import FrameProgress

__all__ = ["SiloSpec", "import_run"]

from dataclasses import dataclass


@dataclass(frozen=True)
class SiloSpec:
    """The silo of foreign dumps [m]: cylinder diameter, orifice diameter, z of the orifice plane."""

    diameter_m: float
    orifice_diameter_m: float
    orifice_height_m: float = 0.0

    def check(self) -> None:
        for opt, v in (("--silo-diameter", self.diameter_m), ("--orifice-diameter", self.orifice_diameter_m)):
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{opt} {v!r}: expected a finite length > 0 in m")
        if not math.isfinite(self.orifice_height_m):
            raise InputError(f"--orifice-height {self.orifice_height_m!r}: expected a finite z in m")
        if self.orifice_diameter_m > self.diameter_m:
            raise InputError(f"--orifice-diameter {self.orifice_diameter_m:g} exceeds --silo-diameter "
                             f"{self.diameter_m:g}")


def import_run(dumps: Sequence[Path], run_dir: Path, silo: SiloSpec, *, contacts: Sequence[Path] = (),
               options: DumpOptions | None = None, overwrite: bool = False,
               timeseries: Path | None = None) -> Path:
    """Make ``run_dir`` from ``dumps``; refuses (InputError / DumpFormatError, exit 2) before writing.
    ``timeseries``: a ``fix print`` file with ``time_s`` and ``discharged_mass_kg`` (optionally
    ``basal_force_N``) columns, used for the discharge curve instead of the frames."""
    from silowf import atomic
    from silowf.discharge import analyse, write_discharge_csv
    from silowf.io import convert_dumps
    from silowf.rundir import DISCHARGE_CSV, RESOLVED_NAME, SUMMARY, TRAJECTORY, RunKind, check_claim, claim

    silo.check()
    run_dir = Path(run_dir)
    check_claim(run_dir, overwrite)
    parent = run_dir.resolve().parent
    if not parent.is_dir():
        raise InputError(f"-o {run_dir}: {parent} is not a folder")
    with tempfile.TemporaryDirectory(prefix=".silowf-import-", dir=parent) as tmp:
        traj = Path(tmp) / TRAJECTORY
        convert_dumps(list(dumps), traj, contact_paths=list(contacts), options=options,
                      on_frame=FrameProgress("import", list(dumps)))
        series, grains = _mass_above(traj, silo)
        if not np.all(np.isfinite(series["time_s"])):
            raise InputError("import: the dumps give no frame times (no ITEM: TIME); give --dt in s")
        m0 = float(series["mass_in_silo_kg"][0])
        bed = grains["bed_height_m"]
        if not (m0 > 0 and bed > 0):
            raise InputError(f"import: no grain above the orifice plane z = {silo.orifice_height_m:g} m in "
                             "the first frame (check --orifice-height)")
        from silowf.scene import GRAVITY

        m_dsilo = m0 / bed * silo.diameter_m
        curve = {"time_s": series["time_s"], "discharged_mass_kg": m0 - series["mass_in_silo_kg"]}
        if timeseries is not None:
            curve = _timeseries_curve(timeseries)
        try:
            result = analyse(curve, grains["mass_kg"], m_dsilo, m_dsilo * GRAVITY, total_mass=m0)
        except ValueError as exc:
            raise InputError(f"import: cannot analyse the discharge of these frames ({exc})") from None
        claim(run_dir, RunKind.RUN, "", overwrite)
        shutil.move(str(traj), run_dir / TRAJECTORY)
    d_m = grains["diameter_m"]
    resolved = {
        "source": "import", "engine": "unknown",
        "silo": {"diameter_m": silo.diameter_m, "orifice_diameter_m": silo.orifice_diameter_m,
                 "base_z_m": silo.orifice_height_m, "height_m": bed * 1.5,
                 "D_over_d_star": silo.orifice_diameter_m / d_m if d_m > 0 else None},
        "grains": {"shape": grains["shape"], "diameter_m": d_m, "length_m": grains["length_m"],
                   "d_star_m": d_m, "aspect_ratio": grains["length_m"] / d_m if d_m > 0 else None,
                   "count": grains["count"]},
    }
    atomic.write_json(run_dir / RESOLVED_NAME, resolved)
    write_discharge_csv(result, run_dir / DISCHARGE_CSV)
    summary = {"status": "finished", "source": "import", "dumps": [os.fspath(p) for p in dumps],
               "n_grains_inserted": grains["count"], "m_Dsilo_kg": m_dsilo, "W_Dsilo_N": m_dsilo * GRAVITY,
               **result.scalars()}
    atomic.write_json(run_dir / SUMMARY, summary)
    return run_dir


def _mass_above(traj_path: Path, silo: SiloSpec):
    """Per frame: time and mass of the grains present above the orifice plane; the grains' sizes."""
    import h5py

    with h5py.File(traj_path, "r") as f:
        mass = f["grains/mass"][()]
        if not np.all(np.isfinite(mass) & (mass > 0)):
            raise InputError("import: the grains have no mass (the dump has no mass column: give --density "
                             "in kg/m^3 with a radius column)")
        t = f["frames/time"][()]
        z0 = silo.orifice_height_m
        m_in = np.empty(t.size)
        pos = f["frames/position"]
        for k in range(t.size):
            z = pos[k, :, 2]
            m_in[k] = float(mass[np.isfinite(z) & (z > z0)].sum())
        z_first = pos[0, :, 2]
        above = np.isfinite(z_first) & (z_first > z0)
        bed = float(np.percentile(z_first[above], 99.0) - z0) if above.any() else 0.0
        diam = f["grains/diameter"][()]
        length = f["grains/length"][()]
        shape = f["grains"].attrs.get("shape", "sphere")
        grains = {"mass_kg": float(np.mean(mass)), "count": int(mass.size), "bed_height_m": bed,
                  "diameter_m": float(np.nanmean(diam)) if np.isfinite(diam).any() else math.nan,
                  "length_m": float(np.nanmax(length)) if np.isfinite(length).any() else math.nan,
                  "shape": shape.decode() if isinstance(shape, bytes) else str(shape)}
    return {"time_s": t, "mass_in_silo_kg": m_in}, grains


def _timeseries_curve(path: Path) -> dict:
    """The discharge columns of a ``fix print`` time series (InputError naming the file and column)."""
    from silowf.io import read_timeseries

    ts = read_timeseries(path)
    missing = [c for c in ("time_s", "discharged_mass_kg") if c not in ts]
    if missing:
        raise InputError(f"--timeseries {path}: no column {missing[0]} (its '# name …' title line has "
                         f"{' '.join(ts)}; needed: time_s discharged_mass_kg [basal_force_N], SI)")
    return {k: ts[k] for k in ("time_s", "discharged_mass_kg", "basal_force_N") if k in ts}
