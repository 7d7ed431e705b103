"""cg speed benchmark (not a test): prints ratios measured in one run.

1. Density problem: N = 1e5 random points in a periodic unit cube, 64^3 grid, Gaussian sigma = h, r_c = 4 sigma.
   native (1 and 2 threads) vs vectorised NumPy (separable exps, batched bincount) vs freud
   density.GaussianDensity (skipped with a message when freud-analysis is not installed).
   "ns per update" = wall time per (particle, grid node inside the cutoff sphere) pair, per core.
2. One frame of a 100 000-grain silo (rods L/d = 3, d = 2.4 mm, silo D = 144 mm) on the (r, z) grid
   (spacing w/2, w = L/4), all fields including the contact stress (~3 contacts per grain with contact
   points, i.e. 2 segments per contact).

Usage: .venv/bin/python benchmarks/cg_speed.py [--quick]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

import cg
from cg import _core


def best_of(fn, repeat=3):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts)


def numpy_density(pos, n, sigma, rc, batch=2000):
    """Well-vectorised NumPy: per-axis exps for a batch, outer product, one bincount per batch."""
    h = 1.0 / n
    K = int(np.ceil(rc / h))
    offs = np.arange(-K, K + 1)
    out = np.zeros(n ** 3)
    inv2s2 = 1.0 / (2 * sigma * sigma)
    c = rc / sigma
    from math import erf, exp, pi, sqrt
    norm = 1.0 / ((2 * pi * sigma * sigma) ** 1.5 * (erf(c / sqrt(2)) - sqrt(2 / pi) * c * exp(-c * c / 2)))
    for s in range(0, len(pos), batch):
        p = pos[s:s + batch]
        k0 = np.floor(p / h - 0.5).astype(np.int64)  # node below
        idx = k0[:, :, None] + offs[None, None, :]  # (B, 3, W)
        d = (idx + 0.5) * h - p[:, :, None]
        d2 = d * d
        e = np.exp(-d2 * inv2s2)
        idx %= n
        w = e[:, 0, :, None, None] * e[:, 1, None, :, None] * e[:, 2, None, None, :]
        r2 = d2[:, 0, :, None, None] + d2[:, 1, None, :, None] + d2[:, 2, None, None, :]
        w = np.where(r2 < rc * rc, w, 0.0)
        flat = (idx[:, 0, :, None, None] * n + idx[:, 1, None, :, None]) * n + idx[:, 2, None, None, :]
        out += np.bincount(flat.ravel(), weights=w.ravel(), minlength=n ** 3)
    return out * norm


def density_benchmark(N=100_000, n=64, quick=False):
    rng = np.random.default_rng(0)
    pos = rng.random((N, 3))
    h = 1.0 / n
    sigma = h
    rc = 4 * sigma
    # number of (particle, node) pairs inside the cutoff sphere (counted exactly)
    K = int(np.ceil(rc / h))
    offs = np.arange(-K, K + 1)
    sub = pos[:2000]
    k0 = np.floor(sub / h - 0.5).astype(np.int64)
    d = ((k0[:, :, None] + offs + 0.5) * h - sub[:, :, None]) ** 2
    r2 = d[:, 0, :, None, None] + d[:, 1, None, :, None] + d[:, 2, None, None, :]
    per_particle = (r2 < rc * rc).sum() / len(sub)
    updates = N * per_particle
    print(f"density problem: N = {N}, grid {n}^3, sigma = h, r_c = 4 sigma, "
          f"{per_particle:.0f} nodes per particle, {updates:.3g} updates")
    q = np.ones((N, 1))
    args = ((0.0, 0.0, 0.0), (h, h, h), (n, n, n), (True, True, True), 0, sigma, rc)

    def native(threads):
        out = np.zeros(n ** 3)
        _core.deposit_points_cart(*args, pos, q, out, None, threads)
        return out

    ref = native(1)
    t1 = best_of(lambda: native(1))
    t2 = best_of(lambda: native(2))
    print(f"  native, 1 thread : {t1 * 1e3:8.1f} ms  {t1 / updates * 1e9:6.2f} ns/update/core")
    print(f"  native, 2 threads: {t2 * 1e3:8.1f} ms  speed-up 1->2 threads {t1 / t2:.2f}x")
    print(f"  mass check (periodic): {ref.sum() * h ** 3 / N - 1:+.2e}")
    Nn = N if not quick else N // 10
    tn = best_of(lambda: numpy_density(pos[:Nn], n, sigma, rc), repeat=1 if not quick else 2) * (N / Nn)
    dn = numpy_density(pos[:1000], n, sigma, rc)
    dc = np.zeros(n ** 3)
    _core.deposit_points_cart(*args, pos[:1000], q[:1000], dc, None, 1)
    print(f"  NumPy (1 core)   : {tn * 1e3:8.1f} ms  {tn / updates * 1e9:6.2f} ns/update  "
          f"-> native is {tn / t1:.1f}x faster per core (agree to {np.abs(dn - dc).max() / dc.max():.1e})")
    try:
        import freud
    except ImportError:
        print("  freud            : skipped (freud-analysis not installed: pip install freud-analysis)")
        return {"t1": t1, "t2": t2, "numpy": tn, "updates": updates}
    box = freud.box.Box.cube(1.0)
    fpos = (pos - 0.5).astype(np.float32)
    for nt in (1, 2):
        freud.parallel.set_num_threads(nt)
        gd = freud.density.GaussianDensity(n, rc, sigma)
        tf = best_of(lambda: gd.compute((box, fpos)))
        print(f"  freud, {nt} thread(s): {tf * 1e3:8.1f} ms  {tf * nt / updates * 1e9:6.2f} ns/update/core "
              f"-> native is {tf * nt / (t1 if nt == 1 else t2 * 2):.1f}x faster per core")
    return {"t1": t1, "t2": t2, "numpy": tn, "updates": updates}


def silo_frame(N=100_000, threads=2, ppw=1.5, contact_path="segments"):
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(1)
    d, L = 2.4e-3, 7.2e-3
    R = 0.072
    vol = np.pi * d * d * (L - d) / 4 + np.pi * d ** 3 / 6
    H = N * vol / 0.6 / (np.pi * R * R)
    r = (R - d / 2) * np.sqrt(rng.random(N))
    t = rng.uniform(0, 2 * np.pi, N)
    pos = np.stack([r * np.cos(t), r * np.sin(t), rng.uniform(d / 2, H, N)], -1)
    vel = rng.normal(scale=0.02, size=(N, 3))
    vel[:, 2] -= 0.2 * np.exp(-(r / 0.02) ** 2)
    ax = rng.normal(size=(N, 3))
    ax /= np.linalg.norm(ax, axis=1, keepdims=True)
    m = np.full(N, 1120 * vol)
    tree = cKDTree(pos)
    _, nb = tree.query(pos, k=4)
    i = np.repeat(np.arange(N), 3)
    j = nb[:, 1:].ravel()
    keep = i < j
    i, j = i[keep], j[keep]
    f = rng.normal(size=(len(i), 3)) * 1e-3
    cp = 0.5 * (pos[i] + pos[j]) + rng.normal(scale=d / 4, size=(len(i), 3))
    w = L / 4
    # r_max = R + r_c so that the mass check covers the kernels of grains at the wall
    grid = cg.AxisymmetricGrid.from_spacing(R + 4 * w, -4 * w, H + 4 * w, w / 2)
    cgc = cg.CoarseGraining(grid, cg.Kernel("gaussian", w, 4.0), nthreads=threads,
                            segment_points_per_width=ppw, contact_path=contact_path)
    contacts = cg.Contacts(i, j, f, cp)
    cgc.compute(pos[:1000], vel[:1000], m[:1000], np.full(1000, vol), ax[:1000])  # warm-up
    t0 = time.perf_counter()
    fl = cgc.compute(pos, vel, m, np.full(N, vol), ax, contacts)
    tt = time.perf_counter() - t0
    t0 = time.perf_counter()
    cgc.compute(pos, vel, m, np.full(N, vol), ax)
    tp = time.perf_counter() - t0
    print(f"silo frame: {N} rods, {len(i)} contacts (2 segments each), (r, z) grid {grid.shape} "
          f"(spacing w/2 = {w / 2 * 1e3:.2f} mm), {threads} threads, contact_path={contact_path!r}"
          + (f", {ppw} points/width along segments" if contact_path == "segments" else ""))
    print(f"  all fields incl. contact stress: {tt:.2f} s   (particles only: {tp:.2f} s)  "
          f"mass check {grid.integrate(fl.density) / m.sum() - 1:+.1e}")
    return tt


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="NumPy reference on 1/10 of the points")
    a = ap.parse_args()
    print(f"cg native core, OpenMP max threads = {_core.max_threads()}")
    density_benchmark(quick=a.quick)
    silo_frame(contact_path="grain")
    silo_frame(contact_path="segments")


if __name__ == "__main__":
    main()
