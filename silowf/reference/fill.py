"""Initial configurations for the reference engine (seeded, non-overlapping)."""

from __future__ import annotations

import math

import numpy as np

from .params import spherocylinder_mass_inertia

__all__ = ["random_fill", "layered_fill", "segment_distances", "random_unit_vectors"]


def random_unit_vectors(rng: np.random.Generator, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def segment_distances(P0, u, Q0, v) -> np.ndarray:
    """Vectorised exact distances between segments P0 + s u and Q0 + t v (s, t in [0, 1]); shapes
    broadcast over a leading axis (Ericson's clamped closest points)."""
    P0, u, Q0, v = (np.asarray(a, dtype=float) for a in (P0, u, Q0, v))
    r = P0 - Q0
    a = np.einsum("...i,...i", u, u)
    e = np.einsum("...i,...i", v, v)
    f = np.einsum("...i,...i", v, r)
    c = np.einsum("...i,...i", u, r)
    b = np.einsum("...i,...i", u, v)
    a, e, f, c, b = np.broadcast_arrays(a, e, f, c, b)
    denom = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-300, np.clip((b * f - c * e) / np.where(denom > 1e-300, denom, 1.0), 0, 1), 0.0)
        s = np.where(a <= 0, 0.0, s)
        t = np.where(e > 0, (b * s + f) / np.where(e > 0, e, 1.0), 0.0)
        s_t0 = np.where(a > 0, np.clip(-c / np.where(a > 0, a, 1.0), 0, 1), 0.0)
        s_t1 = np.where(a > 0, np.clip((b - c) / np.where(a > 0, a, 1.0), 0, 1), 0.0)
    s = np.where(t < 0, s_t0, np.where(t > 1, s_t1, s))
    t = np.clip(t, 0, 1)
    # re-project t for the final s (covers the a <= 0 / e <= 0 cases)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(e > 0, np.clip((b * s + f) / np.where(e > 0, e, 1.0), 0, 1), 0.0)
    dvec = (P0 + s[..., None] * u) - (Q0 + t[..., None] * v)
    return np.linalg.norm(dvec, axis=-1)


def random_fill(
    n: int,
    d: float,
    L: float,
    R_silo: float,
    *,
    seed: int = 0,
    z_bottom: float = 0.0,
    height: float | None = None,
    packing: float = 0.15,
    gap: float = 0.02,
    max_tries: int = 2000,
):
    """Random sequential addition of n rods (diameter d, tip-to-tip L) with uniformly random
    orientations inside the cylinder of radius R_silo, above z_bottom, pairwise separated by at least
    gap*d and at least gap*d from the walls.  The column height defaults to the one giving volume
    fraction `packing`; it grows by 10 % whenever a grain needs more than max_tries attempts.
    Returns (positions (n,3), axes (n,3))."""
    rng = np.random.default_rng(seed)
    r = 0.5 * d
    hl = 0.5 * (L - d)
    V = math.pi * d * d * (L - d) / 4 + math.pi * d**3 / 6
    g = gap * d
    if height is None:
        height = max(L, n * V / (packing * math.pi * R_silo**2))
    rmax = R_silo - r - g
    if rmax <= hl and rmax <= 0:
        raise ValueError("silo too narrow for the grains")
    cell = L + g
    grid: dict[tuple[int, int, int], list[int]] = {}
    X = np.zeros((n, 3))
    A = np.zeros((n, 3))
    zlo = z_bottom + r + g
    k = 0
    tries = 0
    while k < n:
        tries += 1
        if tries > max_tries:
            height *= 1.1
            tries = 0
        a = random_unit_vectors(rng, 1)[0]
        rho = rmax * math.sqrt(rng.random())
        phi = 2 * math.pi * rng.random()
        c = np.array([rho * math.cos(phi), rho * math.sin(phi), zlo + hl * abs(a[2]) + rng.random() * height])
        e0, e1 = c - hl * a, c + hl * a
        if np.hypot(e0[0], e0[1]) > rmax or np.hypot(e1[0], e1[1]) > rmax:
            continue
        if min(e0[2], e1[2]) < zlo:
            continue
        key = tuple(np.floor(c / cell).astype(int))
        cand = []
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for dz in (-1, 0, 1):
                    cand.extend(grid.get((key[0] + dx, key[1] + dy, key[2] + dz), ()))
        if cand:
            cand = np.asarray(cand)
            dist = segment_distances(e0[None, :], (2 * hl * a)[None, :], X[cand] - hl * A[cand], 2 * hl * A[cand])
            if np.any(dist < d + g):
                continue
        X[k] = c
        A[k] = a
        grid.setdefault(key, []).append(k)
        k += 1
        tries = 0
    return X, A


def layered_fill(
    n: int,
    d: float,
    L: float,
    R_silo: float,
    *,
    seed: int = 0,
    z_bottom: float = 0.0,
    gap: float = 0.05,
    tilt: float = 0.05,
):
    """Dense start for benchmarks: horizontal layers of parallel rods (random azimuth per layer, small
    random tilt, random shifts along the rows), clipped to the cylinder, non-overlapping by
    construction (row pitch d(1+gap), layer pitch d(1+gap) + L sin(tilt)).  Returns (positions, axes)."""
    rng = np.random.default_rng(seed)
    r = 0.5 * d
    hl = 0.5 * (L - d)
    pitch = d * (1 + gap) + L * math.sin(tilt)  # keeps tilted rods of neighbouring rows apart
    rmax = R_silo - r - gap * d
    X, A = [], []
    z = z_bottom + r + gap * d + L * math.sin(tilt)
    while len(X) < n:
        psi = rng.uniform(0, math.pi)
        ex = np.array([math.cos(psi), math.sin(psi), 0.0])
        ey = np.array([-math.sin(psi), math.cos(psi), 0.0])
        nrow = int(2 * rmax / pitch) + 1
        for iy in range(nrow):
            y = -rmax + iy * pitch
            half = math.sqrt(max(0.0, rmax * rmax - y * y))
            x = -half + rng.uniform(0, 0.5 * d)
            while x + L <= half and len(X) < n:
                th = rng.uniform(-tilt, tilt)
                ph = rng.uniform(-tilt, tilt)
                a = ex * math.cos(th) + ey * math.sin(th)
                a = a * math.cos(ph) + np.array([0, 0, math.sin(ph)])
                a /= np.linalg.norm(a)
                c = (x + 0.5 * L) * ex + y * ey + np.array([0, 0, z])
                e0, e1 = c - hl * a, c + hl * a
                if np.hypot(*e0[:2]) <= rmax and np.hypot(*e1[:2]) <= rmax:
                    X.append(c)
                    A.append(a)
                x += L * (1 + gap) + rng.uniform(0, 0.3 * d)
            if len(X) >= n:
                break
        z += pitch
    return np.array(X[:n]), np.array(A[:n])


def grain_mass(d: float, L: float, density: float) -> float:
    return spherocylinder_mass_inertia(d, L, density)[0]
