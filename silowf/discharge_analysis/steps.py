"""The jobs of :func:`silowf.discharge.analyse`, in the order it runs them (the numbered steps of
:mod:`silowf.discharge`). Times in s, masses in kg, forces in N, flow rates in grains/s unless named otherwise.
A job that has something to say appends it to the ``notes`` list it is given (the result keeps their order).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
import pandas as pd

from .smoothing import bartlett_smooth, default_window, flow_rate, half_taps


@dataclass(frozen=True)
class Series:
    """The record the analysis works on: uniformly sampled, from the opening on."""

    time_s: np.ndarray
    discharged_mass_kg: np.ndarray
    basal_force_N: np.ndarray  # NaN where not measured
    t_open_s: float
    sample_interval_s: float


@dataclass(frozen=True)
class Extent:
    """When the discharge ran: first grain out, 99.5 % of the mass out, duration ``(t_95 - t_05) / 0.9``."""

    t_first_s: float
    t_end_s: float
    duration_s: float


@dataclass(frozen=True)
class Window:
    """The smoothing window: ``half`` non-zero taps a side, width ``2 (half + 1) dt`` in s, and the rule."""

    half: int
    width_s: float
    rule: str


@dataclass(frozen=True)
class Smoothed:
    """The smoothed record: mass (kg), flow rate (kg/s and grains/s), basal force (N), ``m/m_Dsilo``."""

    discharged_mass_kg: np.ndarray
    flow_rate_kg_per_s: np.ndarray
    flow_rate_grains_per_s: np.ndarray
    basal_force_N: np.ndarray
    mass_in_silo_kg: np.ndarray
    m_over_mDsilo: np.ndarray
    edge_affected: np.ndarray  # within 2h + 1 samples of an end


@dataclass(frozen=True)
class Steady:
    """The transients' length ``tau`` (s) and the steady interval ``[t_a, t_b]`` (s) between them."""

    transient_s: float
    t_a_s: float
    t_b_s: float
    mask: np.ndarray  # the steady samples (edge samples excluded)


@dataclass(frozen=True)
class Rates:
    """Initial and peak flow rates (grains/s), where and when the peak was, ratio and classification."""

    initial: float
    initial_window: dict[str, Any]
    peak: float
    peak_time_s: float
    peak_m_over_mDsilo: float
    ratio: float
    classification: str
    relative_noise: float
    reliable: bool


def _col(ts: Mapping[str, Any] | pd.DataFrame, *names: str, required: bool = True) -> np.ndarray | None:
    """The first of the columns ``names`` the series has, as float64; ValueError (or None) if none."""
    for n in names:
        if isinstance(ts, pd.DataFrame):
            if n in ts.columns:
                return np.asarray(ts[n], dtype=np.float64)
        elif n in ts:
            return np.asarray(ts[n], dtype=np.float64)
    if required:
        raise ValueError(f"time series lacks column {names[0]!r}")
    return None


def clean_series(timeseries: Mapping[str, Any] | pd.DataFrame, t_open: float | None, notes: list[str]) -> Series:
    """Step 1: the finite samples in time order (a repeated time keeps its last sample), from ``t_open`` (s;
    None or NaN: the first sample) on, resampled linearly onto the median spacing if not uniform."""
    t = _col(timeseries, "time_s", "time")
    M = _col(timeseries, "discharged_mass_kg")
    Fb = _col(timeseries, "basal_force_N", required=False)
    if Fb is None:
        Fb = np.full_like(t, np.nan)
    if not (t.shape == M.shape == Fb.shape):
        raise ValueError("time series columns differ in length")
    ok = np.isfinite(t) & np.isfinite(M)
    t, M, Fb = t[ok], M[ok], Fb[ok]
    order = np.argsort(t, kind="stable")
    t, M, Fb = t[order], M[order], Fb[order]
    if t.size:
        keep = np.r_[np.diff(t) > 0, True]  # drop duplicated times (keep the last)
        t, M, Fb = t[keep], M[keep], Fb[keep]
    if t_open is None or not math.isfinite(float(t_open)):
        t_open = float(t[0]) if t.size else math.nan
    else:
        t_open = float(t_open)
        sel = t >= t_open - 1e-12 * max(1.0, abs(t_open))
        t, M, Fb = t[sel], M[sel], Fb[sel]
    if t.size < 4:
        raise ValueError(f"time series too short after the opening ({t.size} samples)")
    dts = np.diff(t)
    dt = float(np.median(dts))
    if np.max(np.abs(dts - dt)) > 1e-6 * dt:
        tu = t[0] + dt * np.arange(int(math.floor((t[-1] - t[0]) / dt + 1e-9)) + 1)
        M = np.interp(tu, t, M)
        Fb = np.interp(tu, t, Fb)
        t = tu
        notes.append(f"non-uniform sampling: resampled linearly onto dt = {dt:.6g} s")
    return Series(time_s=t, discharged_mass_kg=M, basal_force_N=Fb, t_open_s=t_open, sample_interval_s=dt)


def total_mass_of(total_mass: float | None, n_grains: int | None, grain_mass: float,
                  discharged_mass_kg: np.ndarray, notes: list[str]) -> float:
    """The mass in the silo (kg) when the discharge counter reads 0: ``total_mass``, else ``n_grains`` grains
    of ``grain_mass`` (kg), else the final discharged mass (the silo assumed emptied; a note says so)."""
    if total_mass is None and n_grains is not None:
        total_mass = float(n_grains) * grain_mass
    if total_mass is None:
        total_mass = float(np.nanmax(discharged_mass_kg))
        notes.append("total_mass not given: assumed the silo emptied (total = final discharged)")
    return float(total_mass)


def discharge_extent(t: np.ndarray, M: np.ndarray, notes: list[str]) -> Extent:
    """Step 3: first grain out, discharge end (99.5 % of the final discharged mass out) and duration
    ``(t_95 - t_05) / 0.9`` (s); all NaN if no mass left the silo."""
    M0, M1 = float(M[0]), float(np.max(M))
    rising = M > M0
    if not rising.any():
        notes.append("no mass was discharged")
        return Extent(math.nan, math.nan, math.nan)
    t_first = float(t[np.argmax(rising)])
    t_end = float(t[np.argmax(M >= M0 + 0.995 * (M1 - M0))])
    t05 = float(t[np.argmax(M >= M0 + 0.05 * (M1 - M0))])
    t95 = float(t[np.argmax(M >= M0 + 0.95 * (M1 - M0))])
    duration = (t95 - t05) / 0.9 if t95 > t05 else t_end - t_first
    return Extent(t_first, t_end, duration)


def choose_window(duration_s: float, dt: float, n_samples: int, window_s: float | None, window_fraction: float,
                  notes: list[str]) -> Window:
    """Step 3: the smoothing window, ``window_s`` (s) if given, else ``window_fraction`` of the duration (s)
    but at least 8 sampling intervals ``dt`` (s)."""
    if window_s is None:
        W_req = default_window(duration_s, dt, window_fraction)
        rule = (f"default: max({window_fraction:g} x discharge duration, 8 dt)")
    else:
        if not (window_s > 0):
            raise ValueError("window_s must be > 0")
        W_req = float(window_s)
        rule = "given"
    h = half_taps(W_req, dt)
    if 2 * h + 1 > n_samples:
        notes.append("smoothing window longer than the record")
    return Window(half=h, width_s=2.0 * (h + 1) * dt, rule=rule)


def smooth(series: Series, half: int, grain_mass: float, total_mass: float, m_Dsilo: float) -> Smoothed:
    """Steps 2 and 4: the smoothed mass and flow rate, the basal force smoothed once, ``m/m_Dsilo`` with
    ``m`` the mass left in the silo (kg), and the samples the ends affect."""
    t, M = series.time_s, series.discharged_mass_kg
    Ms, Q = flow_rate(t, M, half)
    m_in = total_mass - M
    edge = 2 * half + 1
    idx = np.arange(t.size)
    return Smoothed(discharged_mass_kg=Ms, flow_rate_kg_per_s=Q, flow_rate_grains_per_s=Q / grain_mass,
                    basal_force_N=bartlett_smooth(series.basal_force_N, half), mass_in_silo_kg=m_in,
                    m_over_mDsilo=m_in / m_Dsilo, edge_affected=(idx < edge) | (idx >= t.size - edge))


def steady_interval(t: np.ndarray, extent: Extent, W: float, edge_affected: np.ndarray) -> Steady:
    """Step 5: ``tau = max(W, 5 % T_d)`` (s) after the first grain and before the discharge end (or the
    record's ends, one window ``W`` in) are transients; the samples between, edges excluded, are steady."""
    duration = extent.duration_s
    tau = max(W, 0.05 * duration) if math.isfinite(duration) else W
    if math.isfinite(extent.t_first_s):
        t_a = max(extent.t_first_s + tau, t[0] + W)
        t_b = min(extent.t_end_s - tau, t[-1] - W)
    else:
        t_a = t_b = math.nan
    steady = (t >= t_a) & (t <= t_b) & ~edge_affected if math.isfinite(t_a) else np.zeros(t.size, bool)
    return Steady(transient_s=tau, t_a_s=t_a, t_b_s=t_b, mask=steady)


def initial_flow_rate(t: np.ndarray, Qg: np.ndarray, x: np.ndarray, steady: Steady, W: float, duration_s: float,
                      band: tuple[float, float], notes: list[str]) -> tuple[float, dict[str, Any]]:
    """Step 6: the initial flow rate (grains/s) and the window it was averaged over (``t0_s``, ``t1_s``)."""
    mask, t_a = steady.mask, steady.t_a_s
    lo, hi = sorted(band)
    in_band = mask & (x < hi) & (x > lo)
    span = float(t[in_band][-1] - t[in_band][0]) if in_band.sum() > 1 else 0.0
    if in_band.any() and span >= W:
        return float(np.mean(Qg[in_band])), {"method": f"paper: {hi:g} > m/m_Dsilo > {lo:g}",
                                             "t0_s": float(t[in_band][0]), "t1_s": float(t[in_band][-1])}
    if mask.any():
        length = max(W, 0.1 * duration_s)
        sel = mask & (t <= t_a + length)
        q_init = float(np.mean(Qg[sel])) if sel.any() else math.nan
        return q_init, {"method": "time window after the opening transient (fill too short for the "
                                  f"{hi:g} > m/m_Dsilo > {lo:g} band)",
                        "t0_s": float(t[sel][0]) if sel.any() else math.nan,
                        "t1_s": float(t[sel][-1]) if sel.any() else math.nan}
    notes.append("no steady interval: initial/peak flow rates undetermined")
    return math.nan, {"method": "none (discharge too short for a steady interval)",
                      "t0_s": math.nan, "t1_s": math.nan}


def rates(t: np.ndarray, smoothed: Smoothed, steady: Steady, W: float, duration_s: float,
          band: tuple[float, float], increasing_threshold: float, notes: list[str]) -> Rates:
    """Steps 6 and 7: initial and peak flow rates (grains/s) over the steady interval, their ratio, the
    classification against ``increasing_threshold`` and its Poisson noise ``1/sqrt(grains per window)``."""
    Qg, x, mask = smoothed.flow_rate_grains_per_s, smoothed.m_over_mDsilo, steady.mask
    q_init, init_win = initial_flow_rate(t, Qg, x, steady, W, duration_s, band, notes)
    if mask.any():
        k = int(np.flatnonzero(mask)[np.argmax(Qg[mask])])
        q_peak, t_peak, x_peak = float(Qg[k]), float(t[k]), float(x[k])
    else:
        q_peak = t_peak = x_peak = math.nan
    ratio = q_peak / q_init if (math.isfinite(q_init) and q_init > 0 and math.isfinite(q_peak)) else math.nan
    if math.isfinite(ratio):
        cls = "increasing" if ratio > increasing_threshold else "constant"
    else:
        cls = "undetermined"
    if math.isfinite(q_init) and q_init > 0:
        grains_per_window = q_init * W / 2.0  # effective (equivalent-boxcar) width of a triangle ~ W/2
        noise = 1.0 / math.sqrt(max(grains_per_window, 1e-300))
    else:
        noise = math.nan
    reliable = bool(math.isfinite(noise) and 2.0 * noise <= (increasing_threshold - 1.0))
    if math.isfinite(noise) and not reliable:
        notes.append(f"flow rate noise ~{noise:.0%} per window: classification not reliable "
                     "(too few grains per smoothing window)")
    return Rates(initial=q_init, initial_window=init_win, peak=q_peak, peak_time_s=t_peak,
                 peak_m_over_mDsilo=x_peak, ratio=ratio, classification=cls, relative_noise=noise,
                 reliable=reliable)


def table(series: Series, smoothed: Smoothed, steady: Steady, W_Dsilo: float) -> pd.DataFrame:
    """The ``discharge.csv`` table: the contract columns, then the extra ones (``W_Dsilo`` in N)."""
    t = series.time_s
    return pd.DataFrame({
        "time_s": t,
        "mass_in_silo_kg": smoothed.mass_in_silo_kg,
        "discharged_mass_kg": series.discharged_mass_kg,
        "flow_rate_grains_per_s": smoothed.flow_rate_grains_per_s,
        "basal_force_N": smoothed.basal_force_N,
        "m_over_mDsilo": smoothed.m_over_mDsilo,
        "Fb_over_WDsilo": smoothed.basal_force_N / W_Dsilo,
        "t_since_open_s": t - series.t_open_s,
        "discharged_mass_smoothed_kg": smoothed.discharged_mass_kg,
        "flow_rate_kg_per_s": smoothed.flow_rate_kg_per_s,
        "basal_force_raw_N": series.basal_force_N,
        "edge_affected": smoothed.edge_affected.astype(np.int8),
        "steady": steady.mask.astype(np.int8),
    })
