"""Discharge analysis as in Pongó et al., New J. Phys. 24 (2022) 103036, sections 2 and 4.1.

Pure functions on arrays (no file access except :func:`write_discharge_csv`).

Procedure (:func:`analyse`)
---------------------------
1. The series is restricted to ``t >= t_open`` and must be uniformly sampled (a non-uniform
   series is linearly resampled onto a uniform grid with its median spacing).
2. The discharged mass ``M(t)`` is smoothed by convolution with a Bartlett (triangular) window
   of base width ``W`` (:func:`bartlett_smooth`), differentiated (:func:`numpy.gradient`, second
   order), and the derivative is smoothed again with the same window: flow rate ``Q(t)`` in
   kg/s, reported in grains/s as ``Q / grain_mass``.  The basal force is smoothed once.
3. Window width: ``window_s`` if given (the paper used 1 s for 50-100 s discharges), otherwise
   **5 % of the discharge duration** ``T_d``, but at least 8 sampling intervals.  ``T_d`` is
   the time taken by the central 90 % of the discharged mass divided by 0.9,
   ``(t_95 - t_05) / 0.9``, which ignores the fall delay before the first grain arrives and a
   slow trickle of the last grains.  The *discharge end* ``t_end`` is the time when 99.5 % of
   the final discharged mass has left.  The triangle has ``h`` non-zero
   taps on each side, ``h = max(3, round(W / 2dt) - 1)``, weights ``1 - |k|/(h+1)``; the width
   actually used, ``2 (h+1) dt``, is what the result records as ``window_s``.
4. Edges: before the first smoothing the mass record is extended beyond each end by point
   reflection about the end sample (``M(t0 - k dt) = 2 M(t0) - M(t0 + k dt)``), which continues
   a straight line exactly; the derivative uses second-order differences (also at the ends); the
   second smoothing is a *normalised* convolution (only the weights inside the record, divided
   by their sum), which preserves a constant exactly.  Hence a constant flow rate is recovered
   exactly up to both ends of the record (tested), and for a rate that changes linearly with
   slope ``b`` the error within ``2h + 1`` samples (~ ``W``) of the ends is below
   ``|b| W / 4`` (tested; ~0 farther inside).  Those samples are flagged ``edge_affected`` in
   the table, and they never enter the scalar results below.
5. Transients: the *opening transient* is the first ``tau = max(W, 5 % T_d)`` after the first
   discharged grain; the *final transient* is the last ``tau`` before the discharge end (or the
   end of the record).  The steady interval between them is where the scalars are measured.
6. Initial flow rate: mean of ``Q`` over the steady samples with ``5 > m/m_Dsilo > 4`` (paper,
   section 4.1) if they span at least one window ``W``; otherwise (shorter fills) the mean of
   ``Q`` over ``[t_a, t_a + max(W, 10 % T_d)]`` with ``t_a`` the end of the opening transient.
   ``initial_window`` in the result says which rule applied.
7. Peak flow rate: maximum of ``Q`` over the steady interval (final transient excluded as
   above); ratio = peak / initial; classification ``"increasing"`` if ratio >
   ``increasing_threshold`` (default 1.1, i.e. a 10 % rise, cf. paper figs 4c and 8), else
   ``"constant"``; ``"undetermined"`` when either rate cannot be measured.  The estimated
   relative noise of ``Q`` (Poisson: ``1/sqrt(grains per window)``) is reported, and
   ``classification_reliable`` is false when twice that noise exceeds ``threshold - 1``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pandas as pd

from silowf.errors import InputError
from silowf.rundir import json_safe

from .discharge_analysis import steps
from .discharge_analysis.smoothing import bartlett_smooth, bartlett_weights, default_window, flow_rate

__all__ = [
    "DISCHARGE_COLUMNS",
    "DischargeResult",
    "analyse",
    "bartlett_smooth",
    "bartlett_weights",
    "flow_rate",
    "default_window",
    "settled_bed_height",
    "packing_fraction_settled",
    "fill_mass",
    "write_discharge_csv",
    "read_discharge_csv",
]

#: the contract columns of ``discharge.csv`` (more follow them)
DISCHARGE_COLUMNS = (
    "time_s",
    "mass_in_silo_kg",
    "discharged_mass_kg",
    "flow_rate_grains_per_s",
    "basal_force_N",
    "m_over_mDsilo",
    "Fb_over_WDsilo",
)
EXTRA_COLUMNS = (
    "t_since_open_s",
    "discharged_mass_smoothed_kg",
    "flow_rate_kg_per_s",
    "basal_force_raw_N",
    "edge_affected",
    "steady",
)

PAPER_BAND = (4.0, 5.0)  # initial flow rate while 5 > m/m_Dsilo > 4


# ====================================================================== result
@dataclass
class DischargeResult:
    """Output of :func:`analyse`: ``table`` (a DataFrame; first columns
    :data:`DISCHARGE_COLUMNS`) and the scalars described in the module docstring."""

    table: pd.DataFrame
    initial_flow_rate_grains_per_s: float
    peak_flow_rate_grains_per_s: float
    flow_rate_ratio: float
    classification: str
    window_s: float
    window_half_samples: int
    window_rule: str
    sample_interval_s: float
    t_open_s: float
    t_first_s: float
    t_end_s: float
    discharge_duration_s: float
    transient_s: float
    steady_interval_s: tuple[float, float]
    initial_window: dict[str, Any]
    peak_time_s: float
    peak_m_over_mDsilo: float
    increasing_threshold: float
    relative_noise_estimate: float
    classification_reliable: bool
    grain_mass_kg: float
    total_mass_kg: float
    m_Dsilo_kg: float
    W_Dsilo_N: float
    notes: list[str] = field(default_factory=list)

    @property
    def ratio(self) -> float:
        return self.flow_rate_ratio

    def scalars(self) -> dict[str, Any]:
        """JSON-safe scalars (NaN/inf -> None), for ``summary.json``."""

        keys = (
            "initial_flow_rate_grains_per_s", "peak_flow_rate_grains_per_s", "flow_rate_ratio",
            "classification", "window_s", "window_half_samples", "window_rule",
            "sample_interval_s", "t_open_s", "t_first_s", "t_end_s", "discharge_duration_s",
            "transient_s", "steady_interval_s", "initial_window", "peak_time_s",
            "peak_m_over_mDsilo", "increasing_threshold", "relative_noise_estimate",
            "classification_reliable", "notes",
        )
        return {("flow_rate_classification" if k == "classification" else
                 "smoothing_window_s" if k == "window_s" else k): json_safe(getattr(self, k))
                for k in keys}


# ====================================================================== analysis
def analyse(
    timeseries: Mapping[str, Any] | pd.DataFrame,
    grain_mass: float,
    m_Dsilo: float,
    W_Dsilo: float,
    *,
    total_mass: float | None = None,
    n_grains: int | None = None,
    t_open: float | None = None,
    window_s: float | None = None,
    window_fraction: float = 0.05,
    increasing_threshold: float = 1.1,
    band: tuple[float, float] = PAPER_BAND,
) -> DischargeResult:
    """Flow rate and basal force of one discharge (see the module docstring; each step is a job of
    :mod:`silowf.discharge_analysis.steps`).

    ``timeseries`` has ``time_s``, ``discharged_mass_kg`` and (optionally) ``basal_force_N``.
    ``grain_mass`` is one grain's mass (kg). ``total_mass`` (kg) is the mass in the silo when the discharge
    counter reads 0 (or give ``n_grains``; if neither, the final discharged mass is used, i.e. the silo is
    assumed to have emptied, and a note says so).  ``t_open`` is the opening time (s; default: the first
    sample).  ``m_Dsilo`` / ``W_Dsilo`` are the mass (kg) / weight (N) of a fill of height ``D_silo``.
    ``window_s`` (s) overrides the default window of ``window_fraction`` of the discharge duration.
    """
    notes: list[str] = []
    if not (grain_mass > 0):
        raise ValueError("grain_mass must be > 0")
    if not (m_Dsilo > 0) or not (W_Dsilo > 0):
        raise ValueError("m_Dsilo and W_Dsilo must be > 0")
    series = steps.clean_series(timeseries, t_open, notes)
    t, dt = series.time_s, series.sample_interval_s
    total_mass = steps.total_mass_of(total_mass, n_grains, grain_mass, series.discharged_mass_kg, notes)
    extent = steps.discharge_extent(t, series.discharged_mass_kg, notes)
    window = steps.choose_window(extent.duration_s, dt, t.size, window_s, window_fraction, notes)
    W = window.width_s
    smoothed = steps.smooth(series, window.half, grain_mass, total_mass, m_Dsilo)
    steady = steps.steady_interval(t, extent, W, smoothed.edge_affected)
    r = steps.rates(t, smoothed, steady, W, extent.duration_s, band, increasing_threshold, notes)
    return DischargeResult(
        table=steps.table(series, smoothed, steady, W_Dsilo),
        initial_flow_rate_grains_per_s=r.initial,
        peak_flow_rate_grains_per_s=r.peak,
        flow_rate_ratio=r.ratio,
        classification=r.classification,
        window_s=W,
        window_half_samples=window.half,
        window_rule=window.rule,
        sample_interval_s=dt,
        t_open_s=series.t_open_s,
        t_first_s=extent.t_first_s,
        t_end_s=extent.t_end_s,
        discharge_duration_s=extent.duration_s,
        transient_s=steady.transient_s,
        steady_interval_s=(steady.t_a_s, steady.t_b_s),
        initial_window=r.initial_window,
        peak_time_s=r.peak_time_s,
        peak_m_over_mDsilo=r.peak_m_over_mDsilo,
        increasing_threshold=float(increasing_threshold),
        relative_noise_estimate=r.relative_noise,
        classification_reliable=r.reliable,
        grain_mass_kg=float(grain_mass),
        total_mass_kg=total_mass,
        m_Dsilo_kg=float(m_Dsilo),
        W_Dsilo_N=float(W_Dsilo),
        notes=notes,
    )


# ====================================================================== settled packing
def settled_bed_height(positions, sizes, silo_radius: float, *, cell: float | None = None,
                       wall_margin: float | None = None, axes=None,
                       diameters=None) -> float:
    """Height of the settled bed's top surface above the base (z = 0).

    Each grain's top is ``z + size/2`` (``size`` = diameter for spheres, length for rods: an
    upper bound for a tilted rod).  With ``axes`` (unit axis vectors, (N, 3)) and ``diameters``
    the exact top of a spherocylinder is used instead: ``z + (L - d)/2 |a_z| + d/2``.  Grains
    closer than ``wall_margin`` (default: one median size) to the wall are ignored; the
    remaining disk is cut into square cells of side ``cell`` (default 2 median sizes), the
    highest grain top in each cell is taken, and the bed height is the **median over cells** —
    robust to a few grains perched on top and to a heap-shaped surface (it returns the
    surface's median height).
    """
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    s = np.broadcast_to(np.asarray(sizes, dtype=np.float64), (p.shape[0],))
    half = 0.5 * s
    if axes is not None:
        a = np.asarray(axes, dtype=np.float64).reshape(-1, 3)
        dd = np.broadcast_to(np.asarray(s if diameters is None else diameters, dtype=np.float64),
                             (p.shape[0],))
        half = 0.5 * (s - dd) * np.abs(a[:, 2]) + 0.5 * dd
    ok = np.all(np.isfinite(p), axis=1) & np.isfinite(half)
    p, s, half = p[ok], s[ok], half[ok]
    if p.shape[0] == 0:
        raise ValueError("no grains")
    d = float(np.median(s))
    wall_margin = d if wall_margin is None else float(wall_margin)
    cell = 2.0 * d if cell is None else float(cell)
    r = np.hypot(p[:, 0], p[:, 1])
    inner = r <= silo_radius - wall_margin
    if inner.sum() < 1:
        inner = np.ones(p.shape[0], bool)
    p, half = p[inner], half[inner]
    top = p[:, 2] + half
    ij = np.floor((p[:, :2] + silo_radius) / cell).astype(np.int64)
    key = ij[:, 0] * (int(2 * silo_radius / cell) + 3) + ij[:, 1]
    uniq, inv = np.unique(key, return_inverse=True)
    cmax = np.full(uniq.size, -np.inf)
    np.maximum.at(cmax, inv, top)
    return float(np.median(cmax))


def packing_fraction_settled(positions, volumes, silo_radius: float, bed_height: float,
                             margin: float) -> float:
    """Bulk packing fraction of the settled bed in a central slab away from the boundaries.

    The slab is ``r < R - margin_r`` and ``margin_z < z < bed_height - margin_z`` (away from the
    wall, the base and the free surface); grains count with their whole volume when their centre
    is inside it.  Choose ``margin`` of at least one grain size (e.g. the rod length).  For a
    bed too small for that margin, the margins are reduced to ``margin_z = min(margin,
    bed_height / 4)`` and ``margin_r = min(margin, R / 2)`` with a warning (the estimate is then
    biased by the boundary layers).
    """
    import warnings

    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    v = np.broadcast_to(np.asarray(volumes, dtype=np.float64), (p.shape[0],))
    R0, H, margin = float(silo_radius), float(bed_height), float(margin)
    if not (R0 > 0 and H > 0) or margin < 0:
        raise ValueError("silo_radius and bed_height must be > 0, margin >= 0")
    mz = min(margin, H / 4.0)
    mr = min(margin, R0 / 2.0)
    if mz < margin or mr < margin:
        warnings.warn(
            f"packing_fraction_settled: bed ({H:.3g} m high, radius {R0:.3g} m) too small for a "
            f"margin of {margin:.3g} m; using {mz:.3g} m (height) and {mr:.3g} m (radius)",
            stacklevel=2,
        )
    R = R0 - mr
    z0, z1 = mz, H - mz
    r = np.hypot(p[:, 0], p[:, 1])
    inside = (r < R) & (p[:, 2] > z0) & (p[:, 2] < z1) & np.isfinite(v)
    vol = math.pi * R * R * (z1 - z0)
    return float(np.sum(v[inside]) / vol)


def fill_mass(height: float, silo_diameter: float, packing_fraction: float,
              grain_density: float) -> float:
    """Mass of a fill of ``height`` (e.g. ``m_Dsilo`` for height = D_silo): phi rho pi D^2 H / 4."""
    return packing_fraction * grain_density * math.pi * silo_diameter**2 / 4.0 * height


# ====================================================================== CSV
def write_discharge_csv(result: DischargeResult | pd.DataFrame, path: str | os.PathLike) -> Path:
    """Write the result's table to ``path`` atomically (temporary file, fsync, rename)."""
    table = result.table if isinstance(result, DischargeResult) else result
    missing = [c for c in DISCHARGE_COLUMNS if c not in table.columns]
    if missing:
        raise ValueError(f"table lacks contract column(s) {missing}")
    cols = list(DISCHARGE_COLUMNS) + [c for c in table.columns if c not in DISCHARGE_COLUMNS]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w", newline="") as f:
            table[cols].to_csv(f, index=False, float_format="%.10g")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def read_discharge_csv(path: str | os.PathLike) -> pd.DataFrame:
    """Read a ``discharge.csv``: the columns :data:`DISCHARGE_COLUMNS` numeric (NaN allowed but in
    ``time_s``), at least one row, ``time_s`` finite and increasing.  Raises :class:`InputError`
    naming the file and what was expected (a missing file: ``FileNotFoundError``)."""
    path = Path(path)
    expected = f"a CSV table whose columns start {','.join(DISCHARGE_COLUMNS)}"
    try:
        df = pd.read_csv(path)
    except FileNotFoundError:
        raise
    except pd.errors.EmptyDataError:
        raise InputError(f"{path}: empty file (expected {expected})") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    except (UnicodeDecodeError, pd.errors.ParserError) as exc:
        raise InputError(f"{path}: not a readable CSV table (expected {expected})") from exc
    missing = [c for c in DISCHARGE_COLUMNS if c not in df.columns]
    if missing:
        raise InputError(f"{path}: not a discharge table: no column(s) {', '.join(missing)} "
                         f"(expected {expected})")
    if df.empty:
        raise InputError(f"{path}: no data rows (expected one row per time-series sample)")
    for c in DISCHARGE_COLUMNS:
        col = pd.to_numeric(df[c], errors="coerce")
        bad = np.flatnonzero((col.isna() & df[c].notna()).to_numpy())
        if bad.size:
            r = int(bad[0])
            raise InputError(f"{path}, line {r + 2}: {c} = {str(df[c].iloc[r])[:30]!r} is not a number")
        df[c] = col.astype(float)
    t = df["time_s"].to_numpy()
    ok = np.isfinite(t) & np.concatenate([[True], np.diff(t) > 0])
    if not ok.all():
        r = int(np.argmin(ok))
        raise InputError(f"{path}, line {r + 2}: time_s = {float(t[r])!r} (expected finite times increasing "
                         "from row to row)")
    return df
