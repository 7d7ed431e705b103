"""Grids for coarse-grained fields.  Both grids are cell-centred (nodes at cell centres)."""
from __future__ import annotations

import math

import numpy as np

# Euler-Maclaurin end corrections for the midpoint rule of int_0^inf r f(r) dr at the axis, valid for
# f smooth and even in r (every azimuthal average of a smooth 3D field is): the weights of the first four
# radial cells are r_k dr + delta_k dr^2.  Derived from the Bernoulli polynomials B_2m(1/2); with them
# the radial quadrature error falls from dr^2 f(0)/24 to O(dr^10).
_AXIS_CORRECTION = None


def _axis_correction() -> np.ndarray:
    global _AXIS_CORRECTION
    if _AXIS_CORRECTION is None:
        b = np.array([-1 / 12, 7 / 240, -31 / 1344, 127 / 3840])  # B_2, B_4, B_6, B_8 at 1/2
        rhs = b / (2 * np.arange(4) + 2)
        rk = np.arange(4) + 0.5
        m = rk[None, :] ** (2 * np.arange(4))[:, None]
        _AXIS_CORRECTION = np.linalg.solve(m, rhs)
    return _AXIS_CORRECTION


#: float64 values per node of one Fields (rho 1, phi 1, P 3, V 3, O 9, sigma_c 9, sigma_k 9, L 9, D 9,
#: gamma_dot 1, t 3) and of the working arrays of one compute (deposit buffers, gradient temporaries)
FIELD_VALUES_PER_NODE = 57
WORK_VALUES_PER_NODE = 96


def nodes_for_spacing(extents, spacing: float) -> float:
    """Nodes of a grid of cell size ``spacing`` [m] over the side lengths ``extents`` [m] (as the
    ``from_spacing`` constructors round them); a float, so that it may exceed any array size."""
    return math.prod(max(1.0, float(np.ceil(float(e) / spacing - 1e-9))) for e in extents)


def fields_nbytes(nodes: float, n_fields: int) -> float:
    """Bytes [B] to hold ``n_fields`` Fields on ``nodes`` nodes plus one compute's working arrays."""
    return 8.0 * nodes * (n_fields * FIELD_VALUES_PER_NODE + WORK_VALUES_PER_NODE)


class CartesianGrid:
    """Regular Cartesian grid, cell-centred: node k on axis a sits at lower[a] + (k + 1/2) h[a],
    h = (upper - lower)/shape.  Fields have shape (nx, ny, nz, ...) (x slowest).

    ``periodic``: bool or 3 bools; a periodic axis wraps the kernel (periodic images summed, branch
    vectors of contacts taken as minimum images).  A non-periodic axis drops the part of a kernel that
    falls outside [lower, upper]: for the totals to match the particle totals the grid must cover
    every particle's support (positions +- cutoff).

    Integrals: ``integrate(f) = sum f * h_x h_y h_z`` (midpoint rule; for a smooth kernel fully inside the
    grid this is spectrally accurate).
    """

    kind = "xyz"

    def __init__(self, lower, upper, shape, periodic=False):
        self.lower = np.asarray(lower, dtype=float).reshape(3)
        self.upper = np.asarray(upper, dtype=float).reshape(3)
        self.shape = tuple(int(s) for s in np.broadcast_to(np.asarray(shape), (3,)))
        if any(s < 1 for s in self.shape) or np.any(self.upper <= self.lower):
            raise ValueError("need upper > lower and shape >= 1 on every axis")
        self.periodic = tuple(bool(p) for p in np.broadcast_to(np.asarray(periodic), (3,)))
        self.spacing = (self.upper - self.lower) / np.asarray(self.shape)

    @classmethod
    def from_spacing(cls, lower, upper, spacing, periodic=False):
        lower = np.asarray(lower, float)
        upper = np.asarray(upper, float)
        n = np.maximum(1, np.ceil((upper - lower) / spacing - 1e-9)).astype(int)
        return cls(lower, lower + n * spacing, n, periodic)

    @property
    def coords(self):
        return tuple(self.lower[a] + (np.arange(self.shape[a]) + 0.5) * self.spacing[a] for a in range(3))

    @property
    def x(self):
        return self.coords[0]

    @property
    def y(self):
        return self.coords[1]

    @property
    def z(self):
        return self.coords[2]

    @property
    def cell_volume(self) -> float:
        return float(np.prod(self.spacing))

    @property
    def box(self) -> np.ndarray:
        return self.upper - self.lower

    def points(self) -> np.ndarray:
        x, y, z = np.meshgrid(*self.coords, indexing="ij")
        return np.stack([x, y, z], axis=-1)

    def weights(self) -> np.ndarray:
        """Quadrature weights (shape grid.shape) so that sum(w * f) = integral of f."""
        return np.full(self.shape, self.cell_volume)

    def integrate(self, f) -> np.ndarray:
        f = np.asarray(f)
        return np.tensordot(self.weights(), f, axes=([0, 1, 2], [0, 1, 2]))

    def _core_args(self):
        return (tuple(map(float, self.lower)), tuple(map(float, self.spacing)),
                tuple(int(s) for s in self.shape), self.periodic)

    def attrs(self) -> dict:
        return {"grid": "xyz", "lower_m": self.lower, "upper_m": self.upper, "shape": np.asarray(self.shape),
                "periodic": np.asarray(self.periodic), "node_placement": "cell-centred"}

    def __repr__(self):
        return f"CartesianGrid(lower={tuple(self.lower)}, upper={tuple(self.upper)}, shape={self.shape})"


class AxisymmetricGrid:
    """(r, z) grid around the z axis (x = y = 0), cell-centred: r_k = (k + 1/2) dr, dr = r_max/nr;
    z_l = z_lower + (l + 1/2) dz.  Fields have shape (nr, nz, ...); vector/tensor components are
    cylindrical, ordered (r, theta, z).  Values are exact azimuthal averages of the 3D fields.

    Integrals: ``integrate(f) = sum_k,l W_k dz f(r_k, z_l)`` with W_k = 2 pi (r_k dr + delta_k dr^2):
    the midpoint rule in r (W_k = 2 pi r_k dr, i.e. "2 pi sum rho r dr dz") plus Euler-Maclaurin
    corrections delta_k on the first four cells that remove its dr^2 f(0)/24 error at the axis
    (``weights(corrected=False)`` gives the plain midpoint weights).
    """

    kind = "rz"

    def __init__(self, r_max, z_lower, z_upper, shape):
        self.r_max = float(r_max)
        self.z_lower = float(z_lower)
        self.z_upper = float(z_upper)
        nr, nz = (int(s) for s in shape)
        if nr < 1 or nz < 1 or self.r_max <= 0 or self.z_upper <= self.z_lower:
            raise ValueError("need r_max > 0, z_upper > z_lower and shape >= 1")
        self.shape = (nr, nz)
        self.dr = self.r_max / nr
        self.dz = (self.z_upper - self.z_lower) / nz

    @classmethod
    def from_spacing(cls, r_max, z_lower, z_upper, spacing):
        nr = max(1, int(np.ceil(r_max / spacing - 1e-9)))
        nz = max(1, int(np.ceil((z_upper - z_lower) / spacing - 1e-9)))
        return cls(nr * spacing, z_lower, z_lower + nz * spacing, (nr, nz))

    @property
    def r(self):
        return (np.arange(self.shape[0]) + 0.5) * self.dr

    @property
    def z(self):
        return self.z_lower + (np.arange(self.shape[1]) + 0.5) * self.dz

    @property
    def coords(self):
        return (self.r, self.z)

    @property
    def spacing(self):
        return np.array([self.dr, self.dz])

    def radial_weights(self, corrected: bool = True) -> np.ndarray:
        w = 2 * np.pi * self.r * self.dr
        if corrected:
            d = _axis_correction()
            m = min(4, self.shape[0])
            w[:m] += 2 * np.pi * d[:m] * self.dr ** 2
        return w

    def weights(self, corrected: bool = True) -> np.ndarray:
        return np.repeat(self.radial_weights(corrected)[:, None] * self.dz, self.shape[1], axis=1)

    def integrate(self, f, corrected: bool = True) -> np.ndarray:
        f = np.asarray(f)
        return np.tensordot(self.weights(corrected), f, axes=([0, 1], [0, 1]))

    def _core_args(self):
        return (self.dr, self.z_lower, self.dz, self.shape[0], self.shape[1])

    def attrs(self) -> dict:
        return {"grid": "rz", "r_max_m": self.r_max, "z_lower_m": self.z_lower, "z_upper_m": self.z_upper,
                "shape": np.asarray(self.shape), "node_placement": "cell-centred"}

    def __repr__(self):
        return (f"AxisymmetricGrid(r_max={self.r_max}, z_lower={self.z_lower}, z_upper={self.z_upper}, "
                f"shape={self.shape})")
