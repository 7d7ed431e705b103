"""Throughput of the reference spherocylinder engine (us per rod-step), 1 and 2 OpenMP threads.

Scene as in shared/notes/engines.md: rods L/d = 3 (d = 2.4 mm, paper stiffness k = 2e5, e_n = 0.9,
mu = 0.3, dt = t_c/100), silo of 12 d* diameter with a 6 d* orifice, ~1000 rods, dense settled packing
(layered start, settled under gravity with the plug in), then discharging.  Also N scaling (10^3, 10^4,
10^5 rods): copies of the settled 1000-rod packing side by side on a square lattice (cylinder wall off,
base plate on, grain order shuffled so that memory order is not spatial order), a few hundred steps each:
the same contacts per rod at every N, so the cost per rod-step must stay flat if the engine is linear.

    .venv/bin/python benchmarks/reference_speed.py [--quick]
    .venv/bin/python benchmarks/reference_speed.py --scaling-from RUN_DIR   # N scaling only, tiling the first
        (settled) frame of a reference-engine run directory (e.g. a campaigns/paper-scaled.yaml rod run)
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from silowf.reference import ReferenceEngine, SiloGeometry, layered_fill, params_from_paper, set_threads


def timed(eng, nsteps, threads):
    """Wall-clock us per rod-step (and process CPU us per rod-step, printed: on a shared, loaded
    machine the 1-thread CPU time is the robust number)."""
    set_threads(threads)
    n0 = eng.n
    c0, t0 = time.process_time(), time.perf_counter()
    eng.step(nsteps)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    rs = nsteps * 0.5 * (n0 + eng.n)
    print(f"    [{threads} thread(s): wall {wall / rs * 1e6:.3f}, cpu {cpu / rs * 1e6:.3f} us/rod-step]")
    return wall / rs * 1e6


def settled_engine(n, p, R_silo, R_o, settle_time, seed=1):
    """Layered start settled under gravity (plug in) at dt = t_c/50, then restarted at p.dt."""
    X, A = layered_fill(n, p.d, p.L, R_silo, seed=seed, gap=0.02, tilt=0.03)
    geo = SiloGeometry(R_silo=R_silo, R_orifice=R_o, plug=True)
    ps = p.replace(dt=p.t_c / 50)
    eng = ReferenceEngine(ps, X, A, geometry=geo)
    eng.step(int(settle_time / ps.dt))
    return ReferenceEngine(p, eng.positions, None, eng.velocities, eng.angular_velocities,
                           quaternions=eng.quaternions, geometry=geo)


def tiled_engine(snapshot, copies, p, R_silo, seed=0):
    """`copies` copies of a settled packing (positions, axes) on a square lattice of columns 2 L apart,
    cylinder wall off (the columns stand for a few hundred steps), base plate and plug in; the grain order
    is shuffled (seeded) so that neighbours in space are not neighbours in memory."""
    X, Q = snapshot
    side = math.ceil(math.sqrt(copies))
    pitch = 2 * R_silo + 2 * p.L
    offs = np.array([(pitch * (k % side), pitch * (k // side), 0.0) for k in range(copies)])
    offs -= offs.mean(axis=0) * np.array([1, 1, 0])
    Xs = (X[None, :, :] + offs[:, None, :]).reshape(-1, 3)
    Qs = np.tile(Q, (copies, 1))
    order = np.random.default_rng(seed).permutation(len(Xs))
    geo = SiloGeometry(cylinder=False, R_orifice=0.0, plug=True)
    return ReferenceEngine(p, Xs[order], Qs[order], geometry=geo)


def scaling(snapshot, p, R_silo, plan):
    """µs per rod-step (1 and 2 threads) of tiled copies of a settled packing: (copies, steps) in plan."""
    print("\nN scaling (tiled settled packing, same contacts per rod; shuffled grain order):")
    for copies, steps in plan:
        e2 = tiled_engine(snapshot, copies, p, R_silo)
        e2.step(2)
        us = {th: min(timed(e2, steps, th) for _ in range(3)) for th in (1, 2)}
        print(f"  N = {e2.n:6d}: {us[1]:.3f} us/rod-step (1 thread), {us[2]:.3f} (2 threads), "
              f"contacts/rod {e2.n_contacts / e2.n:.2f}")


def snapshot_from_run(run_dir):
    """(positions, axes) of the first frame (the settled bed) of a run's trajectory.h5, its RefParams and
    silo radius."""
    import json
    from pathlib import Path

    from cg.run_fields import Trajectory
    from silowf.reference.child import params_from_resolved

    run_dir = Path(run_dir)
    p, geo = params_from_resolved(json.loads((run_dir / "scene.resolved.json").read_text()))
    X, _, A = Trajectory(run_dir / "trajectory.h5").frame(0)
    keep = np.isfinite(X).all(axis=1)
    return (X[keep], A[keep]), p, geo.R_silo


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="skip the 10^4 / 10^5 scaling runs")
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--scaling-from", metavar="RUN_DIR", help="only the N scaling, from this run's settled bed")
    args = ap.parse_args()
    if args.scaling_from:
        snap, p, R = snapshot_from_run(args.scaling_from)
        n0 = len(snap[0])
        # short windows: without the cylinder the tiled columns relax and (at soft contacts, overlaps ~1e-3 d)
        # lose contacts within a few hundred steps; 20 steps keep every N at the settled contact number
        scaling(snap, p, R, [(1, 20), (max(1, round(1e4 / n0)), 20), (max(1, round(1e5 / n0)), 20)])
        return
    d, L = 2.4e-3, 7.2e-3
    p = params_from_paper(d, L, 1120.0)
    V = math.pi * d * d * (L - d) / 4 + math.pi * d**3 / 6
    dstar = (6 * V / math.pi) ** (1 / 3)
    R_silo, R_o = 6 * dstar, 3 * dstar
    print(f"dt = {p.dt:.3e} s (t_c/100), d* = {dstar*1e3:.3f} mm, silo D = 12 d*, orifice D = 6 d*")
    set_threads(2)
    t0 = time.perf_counter()
    eng = settled_engine(1000, p, R_silo, R_o, settle_time=0.15)
    print(f"settle 0.15 s: {time.perf_counter()-t0:.1f} s wall, KE/grain = {eng.kinetic_energy()/eng.n:.2e} J, "
          f"contacts/rod = {eng.n_contacts/eng.n:.2f}, listed pairs/rod = {eng._e.n_pairs_listed/eng.n:.1f}")
    snapshot = (eng.positions, eng.axes)
    res = {}
    for th in (1, 2):
        res[("settled", th)] = timed(eng, args.steps, th)
    eng.remove_plug()
    set_threads(2)
    eng.step(int(0.1 / p.dt))  # flow established (first grains below z_remove)
    n_before = eng.n_removed
    for th in (1, 2):
        res[("discharge", th)] = timed(eng, args.steps, th)
    print(f"discharging: {eng.n_removed - n_before} rods left during the timed steps, {eng.n} remain")
    print("\nus per rod-step   1 thread   2 threads   speed-up")
    for ph in ("settled", "discharge"):
        a, b = res[(ph, 1)], res[(ph, 2)]
        print(f"{ph:15s}  {a:9.3f}  {b:10.3f}   {a/b:6.2f}x")
    lig5 = 1.04
    print(f"vs LIGGGHTS multisphere n=5 (1.04 us/rod-step, 1 core): {lig5/res[('settled',1)]:.2f}x settled, "
          f"{lig5/res[('discharge',1)]:.2f}x discharging (1 thread)")
    if args.quick:
        return
    scaling(snapshot, p, R_silo, [(1, 1000), (10, 200), (100, 30)])


if __name__ == "__main__":
    main()
