"""Coarse-graining kernels (truncated, renormalised radial functions)."""
from __future__ import annotations

import math

import numpy as np

from . import _core

KERNEL_TYPES = {"gaussian": 0, "shifted_gaussian": 1, "lucy": 2}


class Kernel:
    """A radial coarse-graining kernel ``phi(|r|)``, compactly supported on ``|r| < cutoff``.

    name
        ``"gaussian"``: truncated Gaussian exp(-r^2/2w^2)/A (the paper's kernel; jumps by
        exp(-c^2/2) phi(0) at the cutoff, c = cutoff/width).
        ``"shifted_gaussian"``: (exp(-r^2/2w^2) - exp(-c^2/2))/A', continuous at the cutoff.
        ``"lucy"``: 105/(16 pi rc^3) (1 + 3q)(1 - q)^3 with q = r/rc, rc = cutoff (C^2 at the cutoff;
        its standard deviation per axis is rc/sqrt(12) ~ 0.289 rc; ``width`` only sets rc).
    width
        Gaussian standard deviation w [m] (the paper: w = L/4).
    cutoff_ratio
        rc = cutoff_ratio * width (the paper: 4).

    Every kernel is renormalised so that its truncated 3D integral is exactly 1.
    """

    def __init__(self, name: str = "gaussian", width: float = 1.0, cutoff_ratio: float = 4.0):
        if name not in KERNEL_TYPES:
            raise ValueError(f"unknown kernel {name!r}; choose one of {sorted(KERNEL_TYPES)}")
        width = float(width)
        cutoff_ratio = float(cutoff_ratio)
        if not (width > 0 and math.isfinite(width)):
            raise ValueError("kernel width must be a positive number")
        if not (cutoff_ratio > 0 and math.isfinite(cutoff_ratio)):
            raise ValueError("cutoff_ratio must be a positive number")
        self.name = name
        self.width = width
        self.cutoff_ratio = cutoff_ratio
        self.type_id = KERNEL_TYPES[name]
        self.norm, self.shift = _core.kernel_info(self.type_id, width, self.cutoff)

    @property
    def cutoff(self) -> float:
        return self.width * self.cutoff_ratio

    def _args(self):
        return (self.type_id, self.width, self.cutoff)

    def __call__(self, r) -> np.ndarray:
        """phi(|r|) [1/m^3] for distances r (any shape)."""
        r = np.asarray(r, dtype=float)
        d2 = np.ascontiguousarray((r * r).ravel())
        out = np.empty_like(d2)
        _core.kernel_values(*self._args(), d2, out)
        return out.reshape(r.shape)

    def psi(self, a, b, x) -> np.ndarray:
        """Exact line integral psi(x) = int_0^1 phi(x - a - s (b - a)) ds [1/m^3] at points x (n, 3)."""
        x = np.ascontiguousarray(np.atleast_2d(np.asarray(x, dtype=float)))
        out = np.empty(x.shape[0])
        _core.psi_points(*self._args(), tuple(map(float, a)), tuple(map(float, b)), x, out)
        return out

    def attrs(self) -> dict:
        return {"kernel": self.name, "width_m": self.width, "cutoff_m": self.cutoff,
                "cutoff_ratio": self.cutoff_ratio}

    def __repr__(self) -> str:
        return f"Kernel({self.name!r}, width={self.width!r}, cutoff_ratio={self.cutoff_ratio!r})"
