"""Estimated cost of a scene (grain-steps, CPU time) from throughput measured on this kind of machine.

Throughput in µs of wall time per grain per step, LIGGGHTS-PUBLIC 3.8.0 on 2 cores (shared notes
engines.md: settled silo, 10 000 discharging steps, dt = 2 µs). Spheres per grain 1, 3, 5, 9.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from .scene import Scene, resolve

#: spheres per grain → (µs/grain-step on 1 rank, on 2 ranks); measured (notes/engines.md).
LIGGGHTS_US_PER_GRAIN_STEP = {1: (0.27, 0.16), 3: (0.69, 0.53), 5: (1.04, 0.71), 9: (1.53, 1.15)}
BEVERLOO_C, BEVERLOO_K = 0.58, 1.4  # spheres (notes/physics.md: C ≈ 0.58, k ≈ 1.3–1.5)


def us_per_grain_step(spheres_per_grain: int, ranks: int) -> float:
    """Interpolated (linear in spheres per grain) wall µs per grain-step; 1 or ≥ 2 ranks."""
    n = sorted(LIGGGHTS_US_PER_GRAIN_STEP)
    col = 0 if ranks <= 1 else 1
    ys = [LIGGGHTS_US_PER_GRAIN_STEP[k][col] for k in n]
    return float(np.interp(spheres_per_grain, n, ys, right=ys[-1] * spheres_per_grain / n[-1]))


def estimate(scene: Scene, ranks: int = 1) -> dict[str, float]:
    """Simulated time (fill + settle + discharge, Beverloo with d*), steps, grain-steps, wall/CPU s."""
    r = resolve(scene)
    g, s = r["grains"], r["silo"]
    fall = math.sqrt(2.0 * g["insert_height_m"] / r["gravity_m_per_s2"])
    settle = fall + 0.1
    rho_b = g["packing_fraction_estimate"] * g["density_kg_m3"]
    width = max(s["orifice_diameter_m"] - BEVERLOO_K * g["d_star_m"], 0.5 * g["d_star_m"])
    rate = BEVERLOO_C * rho_b * math.sqrt(r["gravity_m_per_s2"]) * width ** 2.5  # kg/s
    discharge = min(g["count"] * g["mass_kg"] / rate, scene.time.max_discharge_time)
    sim = settle + discharge
    steps = sim / r["time"]["dt_s"]
    # grains in the box fall linearly during discharge on average: half the grain-steps
    grain_steps = g["count"] * (settle + 0.5 * discharge) / r["time"]["dt_s"]
    us = us_per_grain_step(g["spheres_per_rod"], ranks)
    wall = grain_steps * us * 1e-6
    return {"simulated_s": sim, "steps": steps, "grain_steps": grain_steps, "wall_s": wall,
            "cpu_s": wall * max(1, ranks), "beverloo_rate_kg_s": rate}


#: Whole-run calibration from the accuracy–cost study (``silowf bench accuracy``, docs/accuracy.md): measured
#: CPU seconds of complete runs (settle, discharge, residual heap, dumps; ``cpu_time_s``) divided by the
#: model above, per engine → (factor, spheres per grain measured min, max). The reference engine is given as
#: CPU µs per model grain-step (its cost does not depend on a sphere count).
MEASURED_CPU_OVER_MODEL = {"liggghts": (2.2, 2, 17)}
REFERENCE_CPU_US_PER_MODEL_GRAIN_STEP = 0.8
#: engine CPU seconds per run that do not scale with grain-steps (start-up, insertion, output set-up)
RUN_OVERHEAD_CPU_S = {"liggghts": 2.3, "reference": 0.5}
#: what the study's runs covered: kn/(m_p g/d), dt/t_c, L/d (100–300 grains; the cost per grain-step is
#: nearly independent of N, checked up to 1e5 in the throughput table)
MEASURED_RANGE = {"stiffness_factor": (1e3, 2e5), "dt_fraction": (0.01, 0.063),
                  "aspect_ratio": (3.0, 6.1)}


def estimate_measured(scene: Scene, ranks: int = 1, engine: str | None = None) -> dict[str, float]:
    """:func:`estimate` corrected by the whole-run CPU time measured in the accuracy–cost study; the
    reference engine from its measured CPU µs per grain-step (threads: CPU time ≈ constant)."""
    engine = engine or scene.engine
    e = dict(estimate(scene, ranks))
    if engine == "reference":
        cpu = e["grain_steps"] * REFERENCE_CPU_US_PER_MODEL_GRAIN_STEP * 1e-6 + RUN_OVERHEAD_CPU_S["reference"]
        e.update(cpu_s=cpu, wall_s=cpu / max(1, min(ranks, 2)))
    else:
        f = MEASURED_CPU_OVER_MODEL.get(engine, (1.0, 1, 9))[0]
        o = RUN_OVERHEAD_CPU_S.get(engine, 0.0)
        e.update(cpu_s=e["cpu_s"] * f + o * max(1, ranks), wall_s=e["wall_s"] * f + o)
    e["cpu_s_per_sim_s"] = e["cpu_s"] / e["simulated_s"] if e["simulated_s"] else math.nan
    return e


def outside_measured(scene: Scene, engine: str | None = None) -> list[str]:
    """Why the scene lies far (> 3× or outside the resolution range) from what the measured table covers."""
    r = resolve(scene)
    engine = engine or scene.engine
    why = []
    k = r["contact"]["stiffness_factor"]
    lo, hi = MEASURED_RANGE["stiffness_factor"]
    if not lo / 3 <= k <= 3 * hi:
        why.append(f"kn = {k:g} m_p g/d (measured {lo:g}–{hi:g})")
    f = r["time"]["dt_s"] / r["time"]["contact_time_s"]
    lo, hi = MEASURED_RANGE["dt_fraction"]
    if not lo / 3 <= f <= hi * 1.5:
        why.append(f"dt = {f:.3g} t_c (measured {lo:g}–{hi:g} t_c)")
    a = r["grains"]["aspect_ratio"]
    lo, hi = MEASURED_RANGE["aspect_ratio"]
    if r["grains"]["shape"] == "rod" and not lo / 2 <= a <= hi * 1.5:
        why.append(f"L/d = {a:g} (measured {lo:g}–{hi:g})")
    if engine == "liggghts":
        sp = r["grains"]["spheres_per_rod"]
        _, smin, smax = MEASURED_CPU_OVER_MODEL["liggghts"]
        if sp > smax:
            why.append(f"{sp} spheres per grain (measured ≤ {smax})")
    return why


def print_estimate(scene: Scene, engine: str, ranks: int, stream=None) -> None:
    """One line on stderr (measured whole-run cost); a warning when the scene lies far outside what the
    measured tables cover."""
    stream = stream or sys.stderr
    if engine not in ("liggghts", "reference"):
        return
    e = estimate_measured(scene, ranks, engine)
    print(f"estimate: ≈ {e['simulated_s']:.3g} s simulated, {e['steps']:.3g} steps, {e['grain_steps']:.3g} "
          f"grain-steps, ≈ {e['cpu_s']:.3g} CPU-s ({e['cpu_s_per_sim_s']:.3g} CPU-s per simulated s, "
          f"{e['cpu_s'] / 3600:.3g} CPU-h), ≈ {e['wall_s']:.3g} s wall on {ranks} rank(s) of this machine "
          "(measured throughput × the accuracy–cost study's whole-run calibration, docs/accuracy.md)", file=stream)
    r = resolve(scene)
    if engine == "liggghts" and (r["grains"]["spheres_per_rod"] > max(LIGGGHTS_US_PER_GRAIN_STEP)
                                 or r["grains"]["count"] > 1e5):
        print("estimate: warning: this scene lies outside the measured throughput table "
              "(≤ 9 spheres per grain, ≤ 1e5 grains); the estimate is an extrapolation", file=stream)
    why = outside_measured(scene, engine)
    if why:
        print("estimate: warning: far outside the accuracy–cost study's measured range: " + "; ".join(why),
              file=stream)
