"""The Bartlett (triangular) smoothing window and the flow rate of a discharged-mass record (see
:mod:`silowf.discharge`, steps 2-4). Times in s, masses in kg, rates in kg/s."""

from __future__ import annotations

import math

import numpy as np

#: the fewest non-zero taps on each side of the triangle
MIN_HALF_TAPS = 3


def bartlett_weights(half: int) -> np.ndarray:
    """Triangular weights ``1 - |k|/(half+1)`` for ``k = -half..half`` (not normalised)."""
    half = int(half)
    if half < 0:
        raise ValueError("half must be >= 0")
    k = np.arange(-half, half + 1)
    return 1.0 - np.abs(k) / (half + 1.0)


def _convolve(y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``y`` convolved with ``w`` (same length as ``y``); by FFT for long records."""
    if y.size * w.size > 5e7:
        from ..convolve import fftconvolve

        return fftconvolve(y, w, mode="same")
    return np.convolve(y, w, mode="same")


def bartlett_smooth(y, half: int, edge: str = "normalised") -> np.ndarray:
    """Convolution of ``y`` with the normalised :func:`bartlett_weights` ``(half)``.

    ``edge="normalised"``: near the ends only the weights inside the record are used and
    renormalised, so constants are preserved everywhere and straight lines farther than ``half``
    samples from the ends.  ``edge="reflect"``: the record is extended beyond each end by point
    reflection about the end sample (``y[-k] = 2 y[0] - y[k]``), which continues a straight line
    exactly, so straight lines are preserved up to the ends.  NaN samples count as missing.
    """
    y = np.asarray(y, dtype=np.float64)
    if y.ndim != 1:
        raise ValueError("bartlett_smooth expects a 1-D array")
    if y.size == 0 or half == 0:
        return y.copy()
    w = bartlett_weights(half)
    if edge == "reflect":
        if not np.all(np.isfinite(y)):
            raise ValueError("edge='reflect' needs finite samples")
        p = min(half, y.size - 1)
        ext = np.concatenate([2.0 * y[0] - y[p:0:-1], y, 2.0 * y[-1] - y[-2:-p - 2:-1]])
        num = _convolve(ext, w)
        den = _convolve(np.ones_like(ext), w)
        return (num / den)[p:p + y.size]
    if edge != "normalised":
        raise ValueError("edge must be 'normalised' or 'reflect'")
    ok = np.isfinite(y)
    num = _convolve(np.where(ok, y, 0.0), w)
    den = _convolve(ok.astype(np.float64), w)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = num / den
    out[den <= 1e-12] = np.nan
    return out


def flow_rate(t, discharged_mass, half: int) -> tuple[np.ndarray, np.ndarray]:
    """(smoothed mass, flow rate in mass/s): smooth (point-reflected ends), differentiate
    (second-order central differences), smooth again (normalised ends)."""
    t = np.asarray(t, dtype=np.float64)
    m = np.asarray(discharged_mass, dtype=np.float64)
    if t.size < 3:
        return m.copy(), np.full_like(m, np.nan)
    ms = bartlett_smooth(m, half, edge="reflect")
    dm = np.gradient(ms, t, edge_order=2)
    return ms, bartlett_smooth(dm, half)


def default_window(duration_s: float, dt: float, fraction: float = 0.05,
                   min_samples: int = 8) -> float:
    """The default window width: ``fraction`` of the discharge duration, >= ``min_samples`` dt."""
    w = fraction * duration_s if math.isfinite(duration_s) and duration_s > 0 else 0.0
    return max(w, min_samples * dt)


def half_taps(window_s: float, dt: float) -> int:
    """Non-zero taps on each side of the triangle for a window of ``window_s`` (s) sampled every ``dt`` (s):
    ``max(MIN_HALF_TAPS, round(window_s / 2dt) - 1)``."""
    return max(MIN_HALF_TAPS, int(round(window_s / (2.0 * dt))) - 1)
