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


def print_estimate(scene: Scene, engine: str, ranks: int, stream=None) -> None:
    """One line on stderr; a warning when the scene lies outside the measured throughput table."""
    stream = stream or sys.stderr
    if engine != "liggghts":
        return
    e = estimate(scene, ranks)
    print(f"estimate: ≈ {e['simulated_s']:.3g} s simulated, {e['steps']:.3g} steps, {e['grain_steps']:.3g} "
          f"grain-steps, ≈ {e['wall_s']:.3g} s wall ({e['cpu_s'] / 3600:.3g} CPU-h) on this machine "
          "(measured LIGGGHTS throughput)", file=stream)
    r = resolve(scene)
    if r["grains"]["spheres_per_rod"] > max(LIGGGHTS_US_PER_GRAIN_STEP) or r["grains"]["count"] > 1e5:
        print("estimate: warning: this scene lies outside the measured throughput table "
              "(≤ 9 spheres per grain, ≤ 1e5 grains); the estimate is an extrapolation", file=stream)
