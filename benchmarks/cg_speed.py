"""cg speed benchmark (not a test): prints ratios measured in one run.

Header: the CPU model (/proc/cpuinfo), its vector extensions, and the kernel path the native core takes
(`cg._core.isa()`: avx512, avx2 or baseline; forced with SILOWF_CG_ISA or --isa).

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

--isa all (or a comma list) measures each kernel path of this build in the same run (density problem for
each; the silo frame's grain and default contact paths for each, its ring method with the first).
--compare-core LABEL=PATH (repeatable) loads another build of the module (e.g. the build before a change,
copied aside) and measures it side by side on the same problems, on each of the kernel paths where it can
be forced (a build with set_isa), with this checkout's Python side.  --csv FILE writes one row per
measurement (quoted by docs/cg.md).

Usage: .venv/bin/python benchmarks/cg_speed.py [--quick] [--only density|silo] [--repeat N] [--isa all]
       [--compare-core old=/path/to/_core.so] [--csv benchmarks/results/cg_speed.csv]
"""
from __future__ import annotations

import argparse
import contextlib
import csv
import datetime
import importlib.machinery
import importlib.util
import os
import platform
import time

os.environ.setdefault("OMP_WAIT_POLICY", "passive")  # before the OpenMP runtime starts (import of cg)
# NumPy's BLAS threads would spin in this process (counted in its CPU time); nothing here uses BLAS
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

import cg
import cg.compute
import cg.kernels
from cg import _core


REPEAT = 3
ROWS = []  # CSV rows
RUN = {}   # run-wide CSV columns


def cpu_model():
    """(model name, vector extensions) from /proc/cpuinfo (platform.processor() elsewhere)."""
    try:
        with open("/proc/cpuinfo") as f:
            info = f.read()
    except OSError:
        return platform.processor() or "unknown", ""
    model = next((ln.split(":", 1)[1].strip() for ln in info.splitlines() if ln.startswith("model name")),
                 "unknown")
    flags = next((ln.split(":", 1)[1].split() for ln in info.splitlines() if ln.startswith("flags")), [])
    ext = [f for f in ("avx512f", "avx2", "fma") if f in flags]
    return model, ",".join(ext)


def record(**row):
    ROWS.append({**RUN, "load_avg_1min": round(os.getloadavg()[0], 2), **row})


def load_core(path, name):
    """Another build of the cg._core extension module, loaded from a file under its own name."""
    loader = importlib.machinery.ExtensionFileLoader(name, path)
    spec = importlib.util.spec_from_file_location(name, path, loader=loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


@contextlib.contextmanager
def using(core, isa=None):
    """Run cg with another core module and/or a forced kernel path of it (a build with set_isa)."""
    saved = (cg.compute._core, cg.kernels._core)
    prev = core.isa() if hasattr(core, "set_isa") else None
    cg.compute._core = cg.kernels._core = core
    if isa is not None:
        core.set_isa(isa)
    try:
        yield
    finally:
        cg.compute._core, cg.kernels._core = saved
        if prev is not None:
            core.set_isa(prev)


def core_path(core):
    return core.isa() if hasattr(core, "isa") else "its own (before explicit dispatch)"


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


def density_benchmark(N=100_000, n=64, quick=False, variants=(("new", None, None),)):
    """variants: (label, core module or None for this build, kernel path or None)."""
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

    def native(threads, core=_core):
        out = np.zeros(n ** 3)
        core.deposit_points_cart(*args, pos, q, out, None, threads)
        return out

    res = {"updates": updates}
    first = None
    for label, core, isa in variants:
        core = core or _core
        with using(core, isa):
            path = core_path(core)
            ref = native(1, core)
            w1, c1 = timed(lambda core=core: native(1, core), max(REPEAT, 5))
            w2, c2 = timed(lambda core=core: native(2, core), max(REPEAT, 5))
        print(f"  [{label}, kernel path {path}]")
        print(f"  native, 1 thread : wall {w1 * 1e3:7.1f} ms  CPU {c1 * 1e3:7.1f} ms  "
              f"{c1 / updates * 1e9:5.2f} ns/update/core (CPU)  [{load()}]")
        print(f"  native, 2 threads: wall {w2 * 1e3:7.1f} ms  CPU/thread {c2 / 2 * 1e3:7.1f} ms  "
              f"{c2 / updates * 1e9:5.2f} ns/update/core (CPU)  wall speed-up 1->2 threads {w1 / w2:.2f}x, "
              f"CPU-time scaling {2 * c1 / c2:.2f}x  [{load()}]")
        print(f"  mass check (periodic): {ref.sum() * h ** 3 / N - 1:+.2e}")
        res[label, path] = {"w1": w1, "c1": c1, "w2": w2, "c2": c2}
        if first is None:
            first = (w1, c1, w2, c2)
            res.update(w1=w1, c1=c1, w2=w2, c2=c2)
    w1, c1, w2, c2 = first
    Nn = N if not quick else N // 10
    wn, cn = timed(lambda: numpy_density(pos[:Nn], n, sigma, rc), 1 if not quick else 2)
    wn, cn = wn * (N / Nn), cn * (N / Nn)
    dn = numpy_density(pos[:1000], n, sigma, rc)
    dc = np.zeros(n ** 3)
    _core.deposit_points_cart(*args, pos[:1000], q[:1000], dc, None, 1)
    print(f"  NumPy (1 core)   : wall {wn * 1e3:7.1f} ms  CPU {cn * 1e3:7.1f} ms  {cn / updates * 1e9:5.2f} ns/update"
          f"  -> native is {cn / c1:.1f}x faster per core (CPU; agree to {np.abs(dn - dc).max() / dc.max():.1e})"
          f"  [{load()}]")
    res["numpy_cpu"] = cn

    def rows():
        for key, v in res.items():
            if isinstance(key, tuple):
                for nt in (1, 2):
                    c = v[f"c{nt}"]
                    record(core=key[0], kernel_path=key[1], problem="density 1e5 points 64^3", threads=nt,
                           wall_s=round(v[f"w{nt}"], 4), cpu_s_per_thread=round(c / nt, 4),
                           ns_per_update_per_core=round(c / updates * 1e9, 3),
                           vs_numpy=round(cn / c, 1),
                           vs_freud=round(res[f"freud{nt}_cpu"] / c, 1) if f"freud{nt}_cpu" in res else "")
        record(core="numpy", kernel_path="", problem="density 1e5 points 64^3", threads=1, wall_s=round(wn, 4),
               cpu_s_per_thread=round(cn, 4), ns_per_update_per_core=round(cn / updates * 1e9, 3), vs_numpy=1.0,
               vs_freud="")
        for nt in (1, 2):
            if f"freud{nt}_cpu" in res:
                cf = res[f"freud{nt}_cpu"]
                record(core="freud", kernel_path="", problem="density 1e5 points 64^3", threads=nt,
                       wall_s=round(res[f"freud{nt}_wall"], 4), cpu_s_per_thread=round(cf / nt, 4),
                       ns_per_update_per_core=round(cf / updates * 1e9, 3), vs_numpy=round(cn / cf, 1), vs_freud=1.0)

    try:
        import freud
    except ImportError:
        print("  freud            : skipped (freud-analysis not installed: pip install freud-analysis)")
        rows()
        return res
    box = freud.box.Box.cube(1.0)
    fpos = (pos - 0.5).astype(np.float32)
    for nt in (1, 2):
        freud.parallel.set_num_threads(nt)
        gd = freud.density.GaussianDensity(n, rc, sigma)
        wf, cf = timed(lambda gd=gd: gd.compute((box, fpos)), 1 if quick else None)  # freud is slow
        mine = c1 if nt == 1 else c2
        print(f"  freud, {nt} thread(s): wall {wf * 1e3:7.1f} ms  CPU {cf * 1e3:7.1f} ms  "
              f"{cf / updates * 1e9:5.2f} ns/update/core -> native is {cf / mine:.1f}x faster per core (CPU)"
              f"  [{load()}]")
        res[f"freud{nt}_cpu"] = cf
        res[f"freud{nt}_wall"] = wf
    rows()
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


def silo_frame(S, threads=2, contact_path="segments", label="new", core=None, isa=None, **opts):
    with using(core or _core, isa):
        return _silo_frame(S, threads, contact_path, label, core_path(core or _core), **opts)


def _silo_frame(S, threads, contact_path, label, path, **opts):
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
    print(f"silo frame [{label}, kernel path {path}]: {len(pos)} rods, {len(contacts)} contacts (2 segments "
          f"each), (r, z) grid {grid.shape} (spacing w/2 = {w / 2 * 1e3:.2f} mm), {threads} threads, "
          f"contact_path={contact_path!r}" + (f", {desc}" if desc else ""))
    Fr = np.einsum("ca,cb->ab", contacts.force, pos[contacts.i] - pos[contacts.j])
    S_ = grid.integrate(fl.contact_stress)
    sc_err = max(abs(S_[2, 2] - Fr[2, 2]), abs(S_[0, 0] + S_[1, 1] - Fr[0, 0] - Fr[1, 1]),
                 abs(np.trace(S_) - np.trace(Fr))) / np.abs(Fr).max()
    print(f"  all fields incl. contact stress: wall {wt:6.2f} s  CPU/thread {ct / threads:6.2f} s   "
          f"(particles only: wall {wp:5.2f} s  CPU/thread {cp_ / threads:5.2f} s)  [{load()}]")
    print(f"  mass check {grid.integrate(fl.density) / m.sum() - 1:+.1e}, contact-stress totals "
          f"(zz, rr+tt, trace) {sc_err:.1e} of max |sum f (x) r|")
    what = f"silo frame 1e5 rods, all fields, contact_path={contact_path}" + (f" {desc}" if desc else "")
    record(core=label, kernel_path=path, problem=what, threads=threads, wall_s=round(wt, 3),
           cpu_s_per_thread=round(ct / threads, 3), ns_per_update_per_core="", vs_numpy="", vs_freud="")
    record(core=label, kernel_path=path, problem="silo frame 1e5 rods, particles only", threads=threads,
           wall_s=round(wp, 3), cpu_s_per_thread=round(cp_ / threads, 3), ns_per_update_per_core="", vs_numpy="",
           vs_freud="")
    return wt, ct / threads, fl


def main():
    global REPEAT
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="NumPy reference on 1/10 of the points")
    ap.add_argument("--only", choices=["density", "silo"])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--isa", default="",
                    help="kernel paths to measure: 'all' or a comma list of avx512, avx2, baseline "
                         "(default: the one taken, see SILOWF_CG_ISA)")
    ap.add_argument("--compare-core", action="append", default=[], metavar="LABEL=PATH",
                    help="another build of cg/_core*.so to measure side by side (repeatable)")
    ap.add_argument("--csv", help="write the measurements to this CSV file")
    a = ap.parse_args()
    REPEAT = a.repeat
    model, ext = cpu_model()
    paths = _core.supported_isas() if a.isa == "all" else [p for p in a.isa.split(",") if p] or [_core.isa()]
    unknown = [p for p in paths if p not in _core.supported_isas()]
    if unknown:
        ap.error(f"kernel path(s) {unknown} not supported on this CPU (supported: {_core.supported_isas()})")
    RUN.update(run_utc=datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
               cpu_model=model, cpu_vector_ext=ext, cores=os.cpu_count())
    print(f"CPU: {model} ({os.cpu_count()} cores; vector extensions: {ext or 'none of avx2/avx512f'})")
    print(f"cg native core: kernel path {_core.isa()} (supported: {', '.join(_core.supported_isas())}; "
          f"SILOWF_CG_ISA={os.environ.get('SILOWF_CG_ISA', '')!r}), OpenMP max threads = {_core.max_threads()}, "
          f"{load()}")
    variants = [("new", None, p) for p in paths]
    for spec in a.compare_core:
        label, _, path = spec.partition("=")
        if not path:
            ap.error("--compare-core takes LABEL=PATH")
        core = load_core(path, f"cg_compare_{len(variants)}._core")
        # a build with explicit dispatch runs the same kernel paths as this one, else its own
        variants += [(label, core, p) for p in paths] if hasattr(core, "set_isa") else [(label, core, None)]
    if a.only != "silo":
        density_benchmark(quick=a.quick, variants=variants)
    if a.only != "density":
        S = silo_system()
        silo_frame(S, a.threads, contact_path="grain", isa=paths[0])
        for meth in ("quadrature", "ring"):
            silo_frame(S, a.threads, rz_contact_method=meth, isa=paths[0])
        for label, core, isa in variants[1:]:  # the grain and the default (quadrature) contact paths
            silo_frame(S, a.threads, contact_path="grain", label=label, core=core, isa=isa)
            silo_frame(S, a.threads, label=label, core=core, isa=isa, rz_contact_method="quadrature")
    if a.csv:
        os.makedirs(os.path.dirname(os.path.abspath(a.csv)), exist_ok=True)
        cols = ["run_utc", "cpu_model", "cpu_vector_ext", "cores", "core", "kernel_path", "problem", "threads",
                "wall_s", "cpu_s_per_thread", "ns_per_update_per_core", "vs_numpy", "vs_freud", "load_avg_1min"]
        new = not os.path.exists(a.csv)
        with open(a.csv, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=cols)
            if new:
                w.writeheader()
            w.writerows(ROWS)
        print(f"wrote {len(ROWS)} rows to {a.csv}")


if __name__ == "__main__":
    main()
