"""FFT convolution with NumPy alone (the one SciPy function silowf's discharge analysis used).

``fftconvolve(a, b, mode="same")`` returns what ``scipy.signal.fftconvolve(a, b, mode="same")`` returns
for 1-D real arrays: the full linear convolution, ``len(a) + len(b) - 1`` samples, centred to ``len(a)``
samples (the first kept sample is ``(len(b) - 1) // 2``) — for ``len(a) >= len(b)`` that is also
``np.convolve(a, b, mode="same")``. It costs O(n log n) instead of O(n·m); tests/discharge checks it
against ``np.convolve`` to 1e-12 of the signal's scale.
"""

from __future__ import annotations

import numpy as np


def fftconvolve(a, b, mode: str = "same") -> np.ndarray:
    """Linear convolution of the real 1-D arrays ``a`` and ``b`` through a zero-padded real FFT."""
    if mode != "same":
        raise ValueError(f"fftconvolve: only mode='same' is implemented (got {mode!r})")
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.ndim != 1 or b.ndim != 1 or a.size == 0 or b.size == 0:
        raise ValueError("fftconvolve: needs two non-empty 1-D arrays")
    n_full = a.size + b.size - 1
    n_fft = 1 << (n_full - 1).bit_length()  # a power of two >= n_full: no circular wrap-around
    full = np.fft.irfft(np.fft.rfft(a, n_fft) * np.fft.rfft(b, n_fft), n_fft)[:n_full]
    start = (b.size - 1) // 2
    return full[start:start + a.size]
