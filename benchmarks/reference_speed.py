"""Throughput of the reference spherocylinder engine (us per rod-step), 1 and 2 OpenMP threads.

Scene as in shared/notes/engines.md: rods L/d = 3 (d = 2.4 mm, paper stiffness k = 2e5, e_n = 0.9,
mu = 0.3, dt = t_c/100), silo of 12 d* diameter with a 6 d* orifice, ~1000 rods, dense settled packing
(layered start, settled under gravity with the plug in), then discharging.  Also N scaling (10^3, 10^4,
10^5 rods): copies of the settled 1000-rod packing side by side on a square lattice (cylinder wall off,
base plate on, grain order shuffled so that memory order is not spatial order), a few hundred steps each:
the same contacts per rod at every N, so the cost per rod-step must stay flat if the engine is linear.

Every build is timed on the same two states (settled, discharging; made once by this build and saved),
each timing in a fresh process, builds alternated, best of --repeat.  --baseline REV builds the reference
module of git revision REV (e.g. the commit before a change) into a temporary folder and times it side by
side; --compare-engine LABEL=PATH times an already built module file.  The CPU model and the kernel path
of each build are printed; --csv writes one row per measurement (docs/reference.md quotes
benchmarks/results/reference_speed.csv).  LIGGGHTS is measured in the same run by
benchmarks/reference_vs_liggghts.py (no constants from other machines here).

    .venv/bin/python benchmarks/reference_speed.py [--quick] [--baseline REV] [--csv FILE] [--states NPZ]
    .venv/bin/python benchmarks/reference_speed.py --scaling-from RUN_DIR   # N scaling only, tiling the first
        (settled) frame of a reference-engine run directory (e.g. a campaigns/paper-scaled.yaml rod run)
"""

from __future__ import annotations

import argparse
import csv
import datetime
import importlib.machinery
import importlib.util
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

MODULE = "silowf.reference._refstep"
# the environment before silowf.reference set its defaults: another build's module is loaded without this
# package's Python, so its children run in the environment it had, with the same OpenMP wait policy that
# silowf.reference sets (passive unless the user chose one), so that both builds' idle threads wait alike
USER_ENV = {**os.environ, "OMP_WAIT_POLICY": os.environ.get("OMP_WAIT_POLICY", "passive")}
D, L_ROD, RHO = 2.4e-3, 7.2e-3, 1120.0


def use_engine_module(path: str) -> None:
    """Make `path` (another build of the native module) the one silowf.reference imports: before its import."""
    loader = importlib.machinery.ExtensionFileLoader(MODULE, path)
    spec = importlib.util.spec_from_file_location(MODULE, path, loader=loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    sys.modules[MODULE] = mod


def kernel_path() -> str:
    from silowf.reference import _refstep

    return _refstep.kernel_path() if hasattr(_refstep, "kernel_path") else "scalar (build without kernel_path)"


def cpu_model() -> tuple[str, str]:
    """(model name, vector extensions) from /proc/cpuinfo (platform.processor() elsewhere)."""
    try:
        info = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor() or "unknown", ""
    model = next((ln.split(":", 1)[1].strip() for ln in info.splitlines() if ln.startswith("model name")), "unknown")
    flags = next((ln.split(":", 1)[1].split() for ln in info.splitlines() if ln.startswith("flags")), [])
    return model, ",".join(f for f in ("avx512f", "avx2", "fma") if f in flags)


def scene_params():
    """(RefParams, R_silo, R_orifice) of the benchmark scene."""
    from silowf.reference import params_from_paper

    p = params_from_paper(D, L_ROD, RHO)
    V = math.pi * D * D * (L_ROD - D) / 4 + math.pi * D**3 / 6
    dstar = (6 * V / math.pi) ** (1 / 3)
    return p, 6 * dstar, 3 * dstar


def timed(eng, nsteps, threads):
    """Wall-clock and process-CPU us per rod-step of eng.step(nsteps) (on a shared, loaded machine the
    1-thread CPU time is the robust number)."""
    from silowf.reference import set_threads

    set_threads(threads)
    n0 = eng.n
    c0, t0 = time.process_time(), time.perf_counter()
    eng.step(nsteps)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    rs = nsteps * 0.5 * (n0 + eng.n)
    return wall / rs * 1e6, cpu / rs * 1e6


def settled_engine(n, p, R_silo, R_o, settle_time, seed=1):
    """Layered start settled under gravity (plug in) at dt = t_c/20, then restarted at p.dt."""
    from silowf.reference import ReferenceEngine, SiloGeometry, layered_fill

    X, A = layered_fill(n, p.d, p.L, R_silo, seed=seed, gap=0.02, tilt=0.03)
    geo = SiloGeometry(R_silo=R_silo, R_orifice=R_o, plug=True)
    ps = p.replace(dt=p.t_c / 20)
    eng = ReferenceEngine(ps, X, A, geometry=geo)
    eng.step(int(settle_time / ps.dt))
    return ReferenceEngine(p, eng.positions, None, eng.velocities, eng.angular_velocities,
                           quaternions=eng.quaternions, geometry=geo)


def make_states(path: Path) -> dict:
    """Settled packing (plug in) and the flow 0.1 s after the plug is removed, saved to `path` (npz)."""
    from silowf.reference import set_threads

    p, R_silo, R_o = scene_params()
    set_threads(2)
    t0 = time.perf_counter()
    eng = settled_engine(1000, p, R_silo, R_o, settle_time=0.15)
    info = {"contacts_per_rod": eng.n_contacts / eng.n, "pairs_per_rod": eng._e.n_pairs_listed / eng.n}
    print(f"settle 0.15 s: {time.perf_counter() - t0:.1f} s wall, KE/grain = {eng.kinetic_energy() / eng.n:.2e} J, "
          f"contacts/rod = {info['contacts_per_rod']:.2f}, listed pairs/rod = {info['pairs_per_rod']:.1f}")
    state = {"settled_" + k: getattr(eng, k) for k in ("positions", "velocities", "angular_velocities", "quaternions")}
    eng.remove_plug()
    eng._e.set_dt(p.t_c / 20)
    eng.step(int(0.1 / eng._e.dt))  # flow established (first grains below z_remove), at the coarser step
    state.update({"discharge_" + k: getattr(eng, k)
                  for k in ("positions", "velocities", "angular_velocities", "quaternions")})
    np.savez(path, **state)
    return info


def measure_child(state: str, phase: str, threads: int, steps: int) -> dict:
    """One timing of `steps` steps from a saved state (run in its own process, see main)."""
    from silowf.reference import ReferenceEngine, SiloGeometry

    p, R_silo, R_o = scene_params()
    s = np.load(state)
    geo = SiloGeometry(R_silo=R_silo, R_orifice=R_o, plug=phase == "settled")
    eng = ReferenceEngine(p, s[phase + "_positions"], None, s[phase + "_velocities"],
                          s[phase + "_angular_velocities"], quaternions=s[phase + "_quaternions"], geometry=geo)
    timed(eng, 20, threads)  # warm-up (first list rebuilds, page faults)
    n0, r0, m0 = eng.n, eng._e.n_rebuilds, eng.n_removed
    wall, cpu = timed(eng, steps, threads)
    return {"wall_us": wall, "cpu_us": cpu, "n_rods": n0, "rebuilds": eng._e.n_rebuilds - r0,
            "removed": eng.n_removed - m0, "kernel_path": kernel_path()}


def build_baseline(rev: str, tmp: Path) -> str:
    """The reference module of git revision `rev`, built in `tmp` (its source from `git archive`)."""
    src, build = tmp / "src", tmp / "build"
    src.mkdir(parents=True)
    root = Path(__file__).resolve().parent.parent
    archive = subprocess.run(["git", "-C", str(root), "archive", rev], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
    subprocess.run(["cmake", "-S", str(src), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release",
                    "-DSILOWF_COMPONENTS=reference", f"-DPython_EXECUTABLE={sys.executable}"],
                   check=True, stdout=subprocess.DEVNULL)
    subprocess.run(["cmake", "--build", str(build), "--target", "_refstep", "-j", "2"], check=True,
                   stdout=subprocess.DEVNULL)
    return str(next(build.glob("silowf/reference/_refstep*")))


def run_child(module: str | None, state: Path, phase: str, threads: int, steps: int) -> dict:
    cmd = [sys.executable, __file__, "--child", str(state), "--phase", phase, "--threads", str(threads),
           "--steps", str(steps)]
    if module:
        cmd += ["--engine-module", module]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=USER_ENV if module else None).stdout
    return json.loads(out.strip().splitlines()[-1])


def tiled_engine(snapshot, copies, p, R_silo, seed=0):
    """`copies` copies of a settled packing (positions, axes) on a square lattice of columns 2 L apart,
    cylinder wall off (the columns stand for a few hundred steps), base plate and plug in; the grain order
    is shuffled (seeded) so that neighbours in space are not neighbours in memory."""
    from silowf.reference import ReferenceEngine, SiloGeometry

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


def scaling(snapshot, p, R_silo, plan, record=None):
    """µs per rod-step (1 and 2 threads) of tiled copies of a settled packing: (copies, steps) in plan."""
    print("\nN scaling (tiled settled packing, same contacts per rod; shuffled grain order):")
    for copies, steps in plan:
        e2 = tiled_engine(snapshot, copies, p, R_silo)
        e2.step(2)
        us = {th: min((timed(e2, steps, th) for _ in range(3)), key=lambda r: r[0]) for th in (1, 2)}
        print(f"  N = {e2.n:6d}: {us[1][0]:.3f} us/rod-step (1 thread; CPU {us[1][1]:.3f}), {us[2][0]:.3f} "
              f"(2 threads), contacts/rod {e2.n_contacts / e2.n:.2f}")
        if record:
            for th in (1, 2):
                record(build="this", phase=f"tiled N={e2.n}", n_rods=e2.n, threads=th, steps=steps,
                       wall_us_per_rod_step=round(us[th][0], 4), cpu_us_per_rod_step=round(us[th][1], 4),
                       kernel_path=kernel_path())


def snapshot_from_run(run_dir):
    """(positions, axes) of the first frame (the settled bed) of a run's trajectory.h5, its RefParams and
    silo radius."""
    from cg.run_fields import Trajectory
    from silowf.engines.reference.child import params_from_resolved
    from silowf.resolved import load_resolved

    run_dir = Path(run_dir)
    p, geo = params_from_resolved(load_resolved(run_dir / "scene.resolved.json"))
    X, _, A = Trajectory(run_dir / "trajectory.h5").frame(0)
    keep = np.isfinite(X).all(axis=1)
    return (X[keep], A[keep]), p, geo.R_silo


def spread(xs: list[float]) -> str:
    """'median [min, max]' of timings (us per rod-step)."""
    return f"{float(np.median(xs)):.3f} [{min(xs):.3f}, {max(xs):.3f}]"


def write_csv(path: str, rows: list[dict]) -> None:
    cols = ["run_utc", "cpu_model", "cpu_vector_ext", "cores", "build", "kernel_path", "phase", "n_rods",
            "threads", "steps", "wall_us_per_rod_step", "cpu_us_per_rod_step", "rebuilds", "load_avg_1min"]
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    new = not os.path.exists(path)
    with open(path, "a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        if new:
            w.writeheader()
        w.writerows(rows)
    print(f"wrote {len(rows)} rows to {path}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="skip the 10^4 / 10^5 scaling runs")
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--repeat", type=int, default=2, help="timings per build, phase and thread count (best)")
    ap.add_argument("--baseline", metavar="REV", help="also time the reference module built from git revision REV")
    ap.add_argument("--compare-engine", action="append", default=[], metavar="LABEL=PATH",
                    help="also time this build of silowf.reference._refstep")
    ap.add_argument("--csv", help="append the measurements to this CSV file")
    ap.add_argument("--states", metavar="NPZ", help="the two states: made and saved here if missing, else reused")
    ap.add_argument("--scaling-from", metavar="RUN_DIR", help="only the N scaling, from this run's settled bed")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--phase", help=argparse.SUPPRESS)
    ap.add_argument("--threads", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--engine-module", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.engine_module:
        use_engine_module(args.engine_module)
    if args.child:
        print(json.dumps(measure_child(args.child, args.phase, args.threads, args.steps)))
        return
    model, ext = cpu_model()
    run = {"run_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
           "cpu_model": model, "cpu_vector_ext": ext, "cores": os.cpu_count()}
    rows = []

    def record(**row):
        rows.append({**run, "load_avg_1min": round(os.getloadavg()[0], 2), **row})

    print(f"CPU: {model} ({ext}), {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    if args.scaling_from:
        snap, p, R = snapshot_from_run(args.scaling_from)
        n0 = len(snap[0])
        # short windows: without the cylinder the tiled columns relax and (at soft contacts, overlaps ~1e-3 d)
        # lose contacts within a few hundred steps; 20 steps keep every N at the settled contact number
        scaling(snap, p, R, [(1, 20), (max(1, round(1e4 / n0)), 20), (max(1, round(1e5 / n0)), 20)], record)
        if args.csv:
            write_csv(args.csv, rows)
        return
    p, R_silo, _ = scene_params()
    print(f"dt = {p.dt:.3e} s (t_c/100), silo D = 12 d*, orifice D = 6 d*")
    with tempfile.TemporaryDirectory() as tmp:
        builds = {"this": None}
        for spec in args.compare_engine:
            label, sep, path = spec.partition("=")
            if not sep:
                ap.error("--compare-engine takes LABEL=PATH")
            builds[label] = path
        if args.baseline:
            builds[f"rev {args.baseline}"] = build_baseline(args.baseline, Path(tmp) / "baseline")
        state = Path(args.states) if args.states else Path(tmp) / "states.npz"
        if state.exists():
            print(f"states from {state}")
        else:
            make_states(state)
        res, every = {}, {}  # best (by wall time) and every timing of each build, phase and thread count
        for ph in ("settled", "discharge"):
            for th in (1, 2):
                for _ in range(args.repeat):  # builds alternated, so that a change of load hits all of them
                    for label, mod in builds.items():
                        r = run_child(mod, state, ph, th, args.steps)
                        every.setdefault((label, ph, th), []).append(r)
                        if (label, ph, th) not in res or r["wall_us"] < res[(label, ph, th)]["wall_us"]:
                            res[(label, ph, th)] = r
        for (label, ph, th), r in res.items():
            record(build=label, phase=ph, threads=th, steps=args.steps, n_rods=r["n_rods"], rebuilds=r["rebuilds"],
                   wall_us_per_rod_step=round(r["wall_us"], 4), cpu_us_per_rod_step=round(r["cpu_us"], 4),
                   kernel_path=r["kernel_path"])
        print(f"\n{'build':14s} {'phase':10s} {'1 thread wall (CPU)':>20s} {'2 threads wall':>15s} {'speed-up':>9s}"
              f"   kernel path")
        for label in builds:
            for ph in ("settled", "discharge"):
                a, b = res[(label, ph, 1)], res[(label, ph, 2)]
                print(f"{label:14s} {ph:10s} {a['wall_us']:10.3f} ({a['cpu_us']:.3f}) {b['wall_us']:15.3f} "
                      f"{a['wall_us'] / b['wall_us']:8.2f}x   {a['kernel_path']}")
        for label in list(builds)[1:]:
            for ph in ("settled", "discharge"):
                for th in (1, 2):
                    o, n = res[(label, ph, th)], res[("this", ph, th)]
                    print(f"this build vs {label}, {ph}, {th} thread(s): {o['wall_us'] / n['wall_us']:.2f}x (wall), "
                          f"{o['cpu_us'] / n['cpu_us']:.2f}x (CPU)")
        print(f"\nmedian [min, max] of {args.repeat} timings, us per rod-step:")
        for (label, ph, th), rs in every.items():
            print(f"  {label:14s} {ph:10s} {th} thread(s): " + ", ".join(
                f"{k} {spread([r[k + '_us'] for r in rs])}" for k in ("wall", "cpu")))
        print(f"load average after: {os.getloadavg()[0]:.2f}")
        if not args.quick:
            from silowf.reference import ReferenceEngine, SiloGeometry

            s = np.load(state)
            eng = ReferenceEngine(p, s["settled_positions"], None, quaternions=s["settled_quaternions"],
                                  geometry=SiloGeometry(R_silo=R_silo, R_orifice=0.0, plug=True))
            scaling((eng.positions, eng.axes), p, R_silo, [(1, 1000), (10, 200), (100, 30)], record)
    if args.csv:
        write_csv(args.csv, rows)


if __name__ == "__main__":
    main()
