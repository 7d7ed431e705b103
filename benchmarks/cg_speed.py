"""cg speed benchmark (not a test): prints ratios measured in one run.

1. Density problem: N = 1e5 random points in a periodic unit cube, 64^3 grid, Gaussian sigma = h, r_c = 4 sigma.
   native (1 and 2 threads) vs vectorised NumPy (separable exps, batched bincount) vs freud
   density.GaussianDensity (skipped with a message when freud-analysis is not installed).
   "ns per update" = wall time per (particle, grid node inside the cutoff sphere) pair, per core.
2. One frame of a 100 000-grain silo (rods L/d = 3, d = 2.4 mm, silo D = 144 mm) on the (r, z) grid
   (spacing w/2, w = L/4), all fields including the contact stress (~3 contacts per grain with contact
   points, i.e. 2 segments per contact).

Timing: the machine is shared, so every figure is given as wall time (best of N, perf_counter) AND as
CPU time per thread (process_time / threads, best of N), together with the 1-min load average at the
time of the measurement.  CPU time per thread is the figure to compare between runs on a loaded machine;
wall time is only meaningful when the load average is below the number of cores.  OMP_WAIT_POLICY defaults
to passive here, so that threads waiting at a barrier (for a thread the OS has descheduled) sleep instead of
spinning: CPU time then counts work only.

Usage: .venv/bin/python benchmarks/cg_speed.py [--quick] [--only density|silo] [--repeat N]
"""
from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_WAIT_POLICY", "passive")  # before the OpenMP runtime starts (import of cg)

import numpy as np

import cg
from cg import _core


REPEAT = 3


def load():
    return f"load avg {os.getloadavg()[0]:.2f}/{os.cpu_count()} cores"


def timed(fn, repeat=None):
    """(best wall s, best process CPU s) over `repeat` calls."""
    ws, cs = [], []
    for _ in range(repeat or REPEAT):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        ws.append(time.perf_counter() - t0)
        cs.append(time.process_time() - c0)
    return min(ws), min(cs)


def best_of(fn, repeat=None):
    return timed(fn, repeat)[0]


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
    w1, c1 = timed(lambda: native(1), max(REPEAT, 5))
    w2, c2 = timed(lambda: native(2), max(REPEAT, 5))
    print(f"  native, 1 thread : wall {w1 * 1e3:7.1f} ms  CPU {c1 * 1e3:7.1f} ms  "
          f"{c1 / updates * 1e9:5.2f} ns/update/core (CPU)  [{load()}]")
    print(f"  native, 2 threads: wall {w2 * 1e3:7.1f} ms  CPU/thread {c2 / 2 * 1e3:7.1f} ms  "
          f"{c2 / updates * 1e9:5.2f} ns/update/core (CPU)  wall speed-up 1->2 threads {w1 / w2:.2f}x, "
          f"CPU-time scaling {2 * c1 / c2:.2f}x  [{load()}]")
    print(f"  mass check (periodic): {ref.sum() * h ** 3 / N - 1:+.2e}")
    Nn = N if not quick else N // 10
    wn, cn = timed(lambda: numpy_density(pos[:Nn], n, sigma, rc), 1 if not quick else 2)
    wn, cn = wn * (N / Nn), cn * (N / Nn)
    dn = numpy_density(pos[:1000], n, sigma, rc)
    dc = np.zeros(n ** 3)
    _core.deposit_points_cart(*args, pos[:1000], q[:1000], dc, None, 1)
    print(f"  NumPy (1 core)   : wall {wn * 1e3:7.1f} ms  CPU {cn * 1e3:7.1f} ms  {cn / updates * 1e9:5.2f} ns/update"
          f"  -> native is {cn / c1:.1f}x faster per core (CPU; agree to {np.abs(dn - dc).max() / dc.max():.1e})"
          f"  [{load()}]")
    res = {"w1": w1, "c1": c1, "w2": w2, "c2": c2, "numpy_cpu": cn, "updates": updates}
    try:
        import freud
    except ImportError:
        print("  freud            : skipped (freud-analysis not installed: pip install freud-analysis)")
        return res
    box = freud.box.Box.cube(1.0)
    fpos = (pos - 0.5).astype(np.float32)
    for nt in (1, 2):
        freud.parallel.set_num_threads(nt)
        gd = freud.density.GaussianDensity(n, rc, sigma)
        wf, cf = timed(lambda: gd.compute((box, fpos)))
        mine = c1 if nt == 1 else c2
        print(f"  freud, {nt} thread(s): wall {wf * 1e3:7.1f} ms  CPU {cf * 1e3:7.1f} ms  "
              f"{cf / updates * 1e9:5.2f} ns/update/core -> native is {cf / mine:.1f}x faster per core (CPU)"
              f"  [{load()}]")
        res[f"freud{nt}_cpu"] = cf
    return res


def silo_system(N=100_000, seed=1):
    """Synthetic frame of the paper's silo: N rods L/d = 3 (d = 2.4 mm) in a D = 144 mm cylinder filled at
    packing fraction 0.6 (H ~ 0.3 m for 1e5 grains); each grain in contact with (up to) its 3 nearest
    neighbours (i < j kept once: ~1.5 contacts per grain), contact points near the middle of the branch."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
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
    return dict(pos=pos, vel=vel, m=m, vol=np.full(N, vol), ax=ax, contacts=cg.Contacts(i, j, f, cp),
                L=L, R=R, H=H)


def silo_frame(S, threads=2, contact_path="segments", **opts):
    pos, vel, m, vol, ax, contacts = (S[k] for k in ("pos", "vel", "m", "vol", "ax", "contacts"))
    w = S["L"] / 4
    # r_max = R + r_c so that the mass check covers the kernels of grains at the wall
    grid = cg.AxisymmetricGrid.from_spacing(S["R"] + 4 * w, -4 * w, S["H"] + 4 * w, w / 2)
    cgc = cg.CoarseGraining(grid, cg.Kernel("gaussian", w, 4.0), nthreads=threads,
                            contact_path=contact_path, **opts)
    cgc.compute(pos[:1000], vel[:1000], m[:1000], vol[:1000], ax[:1000])  # warm-up
    out = {}
    wt, ct = timed(lambda: out.setdefault("f", cgc.compute(pos, vel, m, vol, ax, contacts)), max(1, REPEAT - 1))
    wp, cp_ = timed(lambda: cgc.compute(pos, vel, m, vol, ax), max(1, REPEAT - 1))
    fl = out["f"]
    desc = ", ".join(f"{k}={v!r}" for k, v in opts.items())
    print(f"silo frame: {len(pos)} rods, {len(contacts)} contacts (2 segments each), (r, z) grid {grid.shape} "
          f"(spacing w/2 = {w / 2 * 1e3:.2f} mm), {threads} threads, contact_path={contact_path!r}"
          + (f", {desc}" if desc else ""))
    Fr = np.einsum("ca,cb->ab", contacts.force, pos[contacts.i] - pos[contacts.j])
    S_ = grid.integrate(fl.contact_stress)
    sc_err = max(abs(S_[2, 2] - Fr[2, 2]), abs(S_[0, 0] + S_[1, 1] - Fr[0, 0] - Fr[1, 1]),
                 abs(np.trace(S_) - np.trace(Fr))) / np.abs(Fr).max()
    print(f"  all fields incl. contact stress: wall {wt:6.2f} s  CPU/thread {ct / threads:6.2f} s   "
          f"(particles only: wall {wp:5.2f} s  CPU/thread {cp_ / threads:5.2f} s)  [{load()}]")
    print(f"  mass check {grid.integrate(fl.density) / m.sum() - 1:+.1e}, contact-stress totals "
          f"(zz, rr+tt, trace) {sc_err:.1e} of max |sum f (x) r|")
    return wt, ct / threads, fl


def main():
    global REPEAT
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="NumPy reference on 1/10 of the points")
    ap.add_argument("--only", choices=["density", "silo"])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()
    REPEAT = a.repeat
    print(f"cg native core, OpenMP max threads = {_core.max_threads()}, {load()}")
    if a.only != "silo":
        density_benchmark(quick=a.quick)
    if a.only != "density":
        S = silo_system()
        silo_frame(S, a.threads, contact_path="grain")
        methods = ["quadrature", "ring"] if "rz_contact_method" in cg.CoarseGraining.__init__.__code__.co_varnames \
            else [None]
        for meth in methods:
            silo_frame(S, a.threads, **({} if meth is None else {"rz_contact_method": meth}))


if __name__ == "__main__":
    main()
