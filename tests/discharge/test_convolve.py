"""silowf.convolve.fftconvolve (NumPy FFT) replaces scipy.signal.fftconvolve in the discharge smoothing."""

from __future__ import annotations

import numpy as np
import pytest

from silowf import discharge as D
from silowf.convolve import fftconvolve
from silowf.discharge_analysis import smoothing


@pytest.mark.parametrize("n, half", [(1, 0), (50, 3), (4001, 250), (120_001, 1500)])
def test_fft_convolution_equals_direct_convolution(n, half):
    rng = np.random.default_rng(n)
    y = np.cumsum(rng.normal(size=n)) + 3.0
    w = D.bartlett_weights(half)
    direct = np.convolve(y, w, mode="same")
    assert fftconvolve(y, w).shape == direct.shape
    np.testing.assert_allclose(fftconvolve(y, w), direct, rtol=0, atol=1e-12 * np.abs(direct).max())


def test_kernel_longer_than_the_signal_is_centred_like_scipy():
    y, w = np.arange(5.0), np.ones(9)
    full = np.convolve(y, w, mode="full")                      # 13 samples
    np.testing.assert_allclose(fftconvolve(y, w), full[4:9], atol=1e-12)


def test_discharge_smoothing_takes_the_fft_path_with_the_same_result(monkeypatch):
    # a discharged-mass record of 200 001 samples smoothed over ±400 taps: y.size·w.size > 5e7 → FFT path
    t = np.linspace(0.0, 20.0, 200_001)
    m = 0.3 * t + 0.01 * np.sin(7 * t) + np.random.default_rng(0).normal(0, 1e-4, t.size)
    via_fft = D.bartlett_smooth(m, 400, edge="reflect"), D.bartlett_smooth(m, 400)
    calls = []
    monkeypatch.setattr(smoothing, "_convolve", lambda y, w: calls.append(1) or np.convolve(y, w, mode="same"))
    direct = D.bartlett_smooth(m, 400, edge="reflect"), D.bartlett_smooth(m, 400)
    assert calls
    for a, b in zip(via_fft, direct):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * np.abs(b).max())


def test_only_same_mode_and_1d_inputs():
    with pytest.raises(ValueError, match="same"):
        fftconvolve(np.ones(4), np.ones(2), mode="full")
    with pytest.raises(ValueError, match="1-D"):
        fftconvolve(np.ones((2, 2)), np.ones(2))
