"""``stagnant_zone``: how much of the bed stands still, at the (r, z) snapshots of ``silowf fields`` (80 / 60 /
40 / 20 % of the bed height), per case the mean ± sd over its repeats (the paper's figure 7 in numbers).

Every measure is a share of the bed's volume on the cell-centred (r, z) grid: a cell's volume is weighted by
2πr, and the *bed* is the cells with packing fraction φ > :data:`STAGNANT_PHI_MIN` and a finite velocity
(free space above the heap, the empty corners and the dilute jet below the orifice are not bed). With D the
orifice diameter (m), g gravity (m/s²) and v_s = :data:`STAGNANT_VELOCITY` · √(g D) (m/s):

- ``stagnant``: the share of the bed with |v| < v_s. It counts the orifice's projected channel (r ≤ D/2,
  which always flows) in the bed, so it depends on the geometry alone: the channel is (D / D_silo)² of a full
  section — 25 % at D_silo/D = 2.0, 13 % at 2.8 — and a silo where only that channel flows has
  ``stagnant`` = 1 − (D / D_silo)², not 1;
- ``stagnant_outside_channel`` (normalised by the geometry): the same share among the bed cells outside the
  projected channel, r > D/2 — 1 when only the channel flows, 0 when everything outside it moves faster
  than v_s, whatever D / D_silo;
- ``outside_core`` (from the velocity profile, no absolute threshold): the share of the bed outside the
  flowing core. At each height z the axis speed u_ax(z) is the mass-weighted (2πr φ) mean of |v_z| over the
  cells within :data:`AXIS_REGION` · D of the innermost cell holding grains (φ > 0) at that height — the axis,
  unless the free surface dips there (a crater) and the innermost grains are further out; the core at that
  height is the bed from there out to, not including, the first bed cell where
  |v_z| < :data:`CORE_FRACTION` · u_ax(z). A height whose axis speed is itself below v_s has no core. Plug flow
  at r < R_c with the rest still gives 1 − R_c² / R_silo² of a uniform bed; a core as wide as the orifice,
  1 − (D / D_silo)².

Scaling every velocity by s and g by s² (so v_s scales with the velocities) leaves all three unchanged.
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass, fields
from pathlib import Path

import numpy as np
import pandas as pd

from ...campaign.figures import CASE_COLUMNS, _plt, _save, case_keys, case_label, no_data
from ...campaign.store import Store
from ...rundir import FIELDS_H5
from .. import ReportInput
from .runs import resolved

#: stagnant: |v| below this fraction of the orifice velocity scale √(g D); bed: φ above STAGNANT_PHI_MIN
STAGNANT_VELOCITY = 0.05
STAGNANT_PHI_MIN = 0.3
#: the flowing core ends where |v_z| falls below this fraction of the axis speed at that height
CORE_FRACTION = 0.1
#: the axis speed is the mean |v_z| within this fraction of the orifice diameter of the innermost grains
AXIS_REGION = 0.25
#: gravity (m/s²) when a run's resolved scene cannot be read
DEFAULT_G = 9.81


@dataclass(frozen=True)
class StagnantMeasures:
    """The three shares of the bed of one snapshot (dimensionless, 0–1; NaN without bed); see the module doc."""

    stagnant: float
    stagnant_outside_channel: float
    outside_core: float


MEASURES = tuple(f.name for f in fields(StagnantMeasures))


def _share(w: np.ndarray, part: np.ndarray, whole: np.ndarray) -> float:
    total = float(w[whole].sum())
    return float(w[part & whole].sum()) / total if total > 0 else math.nan


def flowing_core(r_m: np.ndarray, phi: np.ndarray, uz_m_per_s: np.ndarray, bed: np.ndarray,
                 orifice_diameter_m: float, v_stag_m_per_s: float) -> np.ndarray:
    """Boolean (nz, nr) mask of the bed cells inside the flowing core (``uz``: |v_z|, NaN where no grains)."""
    w = 2 * np.pi * r_m
    core = np.zeros(bed.shape, bool)
    for i in range(bed.shape[0]):
        grains = np.isfinite(uz_m_per_s[i]) & (phi[i] > 0)
        if not grains.any():
            continue
        sel = grains & (r_m < r_m[grains].min() + AXIS_REGION * orifice_diameter_m)
        mass = w[sel] * phi[i, sel]
        u_ax = float(np.average(uz_m_per_s[i, sel], weights=mass))
        if u_ax < v_stag_m_per_s:
            continue
        slow = bed[i] & (uz_m_per_s[i] < CORE_FRACTION * u_ax)
        end = int(np.argmax(slow)) if slow.any() else len(r_m)
        core[i, :end] = bed[i, :end]
    return core


def snapshot_measures(r_m: np.ndarray, phi: np.ndarray, velocity_m_per_s: np.ndarray, orifice_diameter_m: float,
                      g_m_per_s2: float = DEFAULT_G) -> StagnantMeasures:
    """The measures of one (r, z) snapshot: ``r_m`` (nr,) cell-centred radii in increasing order, ``phi``
    (nz, nr) packing fraction, ``velocity_m_per_s`` (nz, nr, 3) in (r, θ, z) components."""
    r = np.asarray(r_m, float)
    phi = np.asarray(phi, float)
    vel = np.asarray(velocity_m_per_s, float)
    speed = np.linalg.norm(vel, axis=-1)
    v_stag = STAGNANT_VELOCITY * math.sqrt(g_m_per_s2 * orifice_diameter_m)
    bed = (phi > STAGNANT_PHI_MIN) & np.isfinite(speed)
    w = np.broadcast_to(2 * np.pi * r[None, :], phi.shape)
    still = bed & (speed < v_stag)
    outside = bed & (r[None, :] > orifice_diameter_m / 2)
    core = flowing_core(r, phi, np.abs(vel[..., 2]), bed, orifice_diameter_m, v_stag)
    return StagnantMeasures(_share(w, still, bed), _share(w, still, outside), _share(w, bed & ~core, bed))


def stagnant_measures(fields_h5: Path, orifice_diameter_m: float,
                      g_m_per_s2: float = DEFAULT_G) -> dict[str, StagnantMeasures]:
    """The measures of every (r, z) snapshot of a ``silowf fields`` file, by snapshot name (read only)."""
    import h5py

    with h5py.File(fields_h5, "r") as f:
        return {name: snapshot_measures(snap["grid/r"][()], snap["packing_fraction"][()], snap["velocity"][()],
                                        orifice_diameter_m, g_m_per_s2)
                for name, snap in f["snapshots"].items()}


STAGNANT_COLUMNS = CASE_COLUMNS + ["snapshot", "n_runs", "stagnant_mean", "stagnant_std"] + \
    [f"{m}_{s}" for m in MEASURES[1:] for s in ("mean", "std")]


def stagnant_table(store: Store, df: pd.DataFrame) -> pd.DataFrame:
    """``stagnant_zone.csv``: per case and snapshot the mean and sd over the finished runs with a fields file
    (``n_runs``: the runs with a finite ``stagnant``). Reads run directories only."""
    rec = []
    for case_id, g in df[df["status"] == "finished"].groupby("case_id", sort=False):
        per_run = []
        for _, row in g.iterrows():
            path = store.run_dir(row["run_id"]) / FIELDS_H5
            if path.is_file():
                res = resolved(store, row["run_id"])
                per_run.append(stagnant_measures(path, float(row["orifice_diameter_m"]),
                                                 res.gravity_m_per_s2 if res else DEFAULT_G))
        for snap in sorted(set().union(*per_run), reverse=True):
            values = np.array([astuple(p[snap]) for p in per_run if snap in p], float).reshape(-1, len(MEASURES))
            row = {**case_keys(case_id, g), "snapshot": snap, "n_runs": int(np.isfinite(values[:, 0]).sum())}
            for name, col in zip(MEASURES, values.T):
                v = col[np.isfinite(col)]
                row[f"{name}_mean"] = v.mean() if v.size else math.nan
                row[f"{name}_std"] = v.std(ddof=1) if v.size > 1 else math.nan
            rec.append(row)
    return pd.DataFrame(rec, columns=STAGNANT_COLUMNS)


PANELS = (("stagnant", rf"stagnant ($|v| < {STAGNANT_VELOCITY:g}\sqrt{{gD}}$)"),
          ("stagnant_outside_channel", r"stagnant at $r > D/2$"),
          ("outside_core", rf"outside the core ($|v_z| < {CORE_FRACTION:g}\,v_\mathrm{{axis}}$)"))


def stagnant_zone(inp: ReportInput) -> list[Path]:
    plt = _plt()
    data = stagnant_table(inp.store, inp.table)
    fig, axes = plt.subplots(1, len(PANELS), figsize=(12, 3.6), sharey=True)
    for ax, (name, title) in zip(axes, PANELS):
        for _, c in data.groupby("case_id", sort=False):
            ax.errorbar(range(len(c)), c[f"{name}_mean"], yerr=c[f"{name}_std"].fillna(0), marker="o", capsize=2,
                        label=case_label(c, aspect=True, tex=True))
            ax.set_xticks(range(len(c)), [s.replace("bed_", "").replace("pct", " %") for s in c["snapshot"]])
        ax.set_xlabel("snapshot (bed height)")
        ax.set_title(title)
    axes[0].set_ylabel("share of the bed")
    if len(data):
        axes[0].legend()
    else:
        no_data(axes, "no fields.h5 (run silowf fields RUN_DIR)", at=1)
    fig.suptitle(f"campaign {inp.campaign.name}: stagnant zone (mean ± sd over repeats)")
    return _save(fig, data, inp.out_dir, "stagnant_zone", inp.formats)
