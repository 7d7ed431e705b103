"""Throughput of the LIGGGHTS and LAMMPS engines side by side on one scene, in grain-steps per second.

    python benchmarks/engines_speed.py [--shape sphere|rod] [--grains 1500] [--discharge 0.1] [--np 1]
    python benchmarks/engines_speed.py --scene campaigns/scenes/ci-spheres.yaml

Both engines run the same scene (the built-in one: a 12 d* silo with a 6 d* orifice, the paper's
contact law at k = 2e4, as in the throughput table of the shared engine notes; or ``--scene``) through
their silowf ``prepare``/``execute`` — the full fill → settle → open → discharge input, dumps off.
Throughput is read from the engines' own logs: every ``run`` prints ``Loop time of T on P procs for N
steps with M atoms``; grain-steps/s = Σ N·M/(spheres per grain) / Σ T, reported for the settle phase and
for the discharge (for LAMMPS this includes the orifice-rim callback, which exists only once the
orifice is open), plus grain-steps per CPU-second of the whole run (robust when the machine is shared).
The engines run alternately ``--repeat`` times and the best of each is kept. Prints the LAMMPS/LIGGGHTS
ratios.
"""

from __future__ import annotations

import argparse
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from silowf.engines import get_engine  # noqa: E402
from silowf.scene import load_scene, resolve, scene_from_dict  # noqa: E402

LOOP = re.compile(r"^Loop time of ([-+0-9.eE]+) on (\d+) procs for (\d+) steps with (\d+) atoms")
LOGS = {"liggghts": "log.liggghts", "lammps": "log.lammps"}


def builtin_scene(shape: str, grains: int, discharge: float):
    g = {"shape": "sphere", "diameter": "2.4 mm", "count": grains}
    if shape == "rod":
        g.update(shape="rod", aspect_ratio=3, spheres_per_rod=3)
    return scene_from_dict({
        "name": f"bench-{shape}", "seed": 4242, "silo": {"diameter": "12 d*", "orifice_diameter": "6 d*"},
        "grains": g, "contact": {"stiffness_factor": 2e4, "friction": 0.5 if shape == "sphere" else 0.3},
        "time": {"dt_fraction": 0.05 if shape == "sphere" else 0.04, "max_settle_time": 1.5,
                 "max_discharge_time": discharge, "clog_time": max(discharge, 0.2)},
        "measure": ["discharge", "basal_force"]})


def loop_rows(log: Path) -> list[tuple[float, int, int]]:
    """(loop seconds, steps, atoms) of every run in an engine log."""
    rows = [LOOP.match(ln) for ln in log.read_text(errors="replace").splitlines()]
    return [(float(m.group(1)), int(m.group(3)), int(m.group(4))) for m in rows if m]


def run_engine(engine: str, scene, ranks: int, workdir: Path) -> dict[str, float]:
    eng = get_engine(engine)
    scene = scene.model_copy(update={"engine": engine})
    eng.check(scene, ranks)
    run_dir = workdir / engine
    shutil.rmtree(run_dir, ignore_errors=True)
    res = eng.prepare(scene, run_dir, ranks)
    per = res.atoms_per_grain
    lines: list[str] = []
    on_line = lines.append

    t0 = time.perf_counter()
    result = eng.execute(run_dir, ranks, on_line, None, 3600)
    wall = time.perf_counter() - t0
    if result.returncode != 0:
        err = next((ln for ln in lines if ln.startswith("ERROR")), f"exit {result.returncode}")
        raise SystemExit(f"{engine}: {err}")
    rows = loop_rows(run_dir / LOGS[engine])
    # phases by order of runs: fill (1 run), settle (until the open phase), open, discharge
    phase_of_run = _phases(run_dir / LOGS[engine])
    out = {"wall_s": wall, "cpu_s": result.cpu_time_s}
    for phase in ("settle", "discharge"):
        sel = [r for r, p in zip(rows, phase_of_run) if p == phase]
        t = sum(r[0] for r in sel)
        gs = sum(r[1] * r[2] / per for r in sel)
        out[f"{phase}_grain_steps"] = gs
        out[f"{phase}_loop_s"] = t
        out[f"{phase}_grain_steps_per_s"] = gs / t if t > 0 else float("nan")
    t = out["settle_loop_s"] + out["discharge_loop_s"]
    out["total_grain_steps_per_s"] = (out["settle_grain_steps"] + out["discharge_grain_steps"]) / t
    all_gs = sum(r[1] * r[2] / per for r in rows)
    out["grain_steps_per_cpu_s"] = all_gs / result.cpu_time_s if result.cpu_time_s > 0 else float("nan")
    out["grains"] = res.grains.count
    out["dt_s"] = res.time.dt_s
    return out


def _phases(log: Path) -> list[str]:
    """The phase each ``Loop time`` line belongs to, from the SILOWF_PHASE markers in the log.

    LIGGGHTS echoes its ``print`` commands into the log; LAMMPS' child prints markers to stdout only, so
    for LAMMPS the phases are recovered from the run commands it logged (``run N pre yes`` opens each
    phase after fill: settle, open)."""
    phase, out = "fill", []
    text = log.read_text(errors="replace").splitlines()
    lammps = log.name == "log.lammps"
    pre_yes = 0
    for ln in text:
        if not lammps and ln.startswith("SILOWF_PHASE"):
            phase = ln.split()[1]
        if lammps and ln.startswith("run ") and "pre yes" in ln:
            pre_yes += 1
            phase = {1: "fill", 2: "settle", 3: "open"}.get(pre_yes, phase)
        if lammps and ln.startswith("run ") and "pre no" in ln and phase == "open":
            phase = "discharge"
        if LOOP.match(ln):
            out.append(phase)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", help="scene YAML (default: the built-in silo)")
    ap.add_argument("--shape", choices=["sphere", "rod"], default="sphere")
    ap.add_argument("--grains", type=int, default=1500)
    ap.add_argument("--discharge", type=float, default=0.1, help="simulated seconds of discharge")
    ap.add_argument("--np", type=int, default=1, help="MPI ranks for both engines")
    ap.add_argument("--engines", default="liggghts,lammps")
    ap.add_argument("--repeat", type=int, default=2, help="alternate the engines this many times, keep the best")
    ap.add_argument("--keep", help="keep the run directories here")
    a = ap.parse_args(argv)
    scene = load_scene(a.scene) if a.scene else builtin_scene(a.shape, a.grains, a.discharge)
    res = resolve(scene)
    work = Path(a.keep) if a.keep else Path(tempfile.mkdtemp(prefix="silowf-engines-"))
    print(f"scene {scene.name}: {res.grains.count} {res.grains.shape}s "
          f"({res.grains.spheres_per_rod} sphere(s) each), dt = {res.time.dt_s * 1e6:.3g} µs, "
          f"{a.np} rank(s)")
    results: dict[str, dict[str, float]] = {}
    keys = ("settle_grain_steps_per_s", "discharge_grain_steps_per_s", "total_grain_steps_per_s",
            "grain_steps_per_cpu_s")
    try:
        for rep in range(a.repeat):
            for engine in a.engines.split(","):
                r = run_engine(engine, scene, a.np, work)
                print(f"  [{rep + 1}/{a.repeat}] {engine:9s} settle {r['settle_grain_steps_per_s'] / 1e6:6.3f}  "
                      f"discharge {r['discharge_grain_steps_per_s'] / 1e6:6.3f}  per CPU-s "
                      f"{r['grain_steps_per_cpu_s'] / 1e6:6.3f} M grain-steps/s (wall {r['wall_s']:.1f} s, "
                      f"cpu {r['cpu_s']:.1f} s)", flush=True)
                best = results.setdefault(engine, dict(r))
                for k in keys:
                    best[k] = max(best[k], r[k])
    finally:
        if not a.keep:
            shutil.rmtree(work, ignore_errors=True)
    for engine, r in results.items():
        print(f"{engine:9s} best: settle {r['settle_grain_steps_per_s'] / 1e6:6.3f}  discharge "
              f"{r['discharge_grain_steps_per_s'] / 1e6:6.3f}  all {r['total_grain_steps_per_s'] / 1e6:6.3f}  "
              f"per CPU-s {r['grain_steps_per_cpu_s'] / 1e6:6.3f} M grain-steps/s "
              f"({1e6 / r['total_grain_steps_per_s']:.3f} µs per grain-step)")
    if {"liggghts", "lammps"} <= set(results):
        g, m = results["liggghts"], results["lammps"]
        print("ratio LAMMPS / LIGGGHTS (grain-steps/s): settle "
              f"{m['settle_grain_steps_per_s'] / g['settle_grain_steps_per_s']:.2f}, discharge "
              f"{m['discharge_grain_steps_per_s'] / g['discharge_grain_steps_per_s']:.2f}, all "
              f"{m['total_grain_steps_per_s'] / g['total_grain_steps_per_s']:.2f}, per CPU-s "
              f"{m['grain_steps_per_cpu_s'] / g['grain_steps_per_cpu_s']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
