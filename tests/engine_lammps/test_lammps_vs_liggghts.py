"""The same small sphere silo on LIGGGHTS and on LAMMPS: the flow rates agree within the engines'
run-to-run spread (four seeds each). Needs the LIGGGHTS binary (``engine`` marker).

Measured (docs/lammps.md): the LAMMPS mean is ≈ 9 % below LIGGGHTS', about one single-run standard
deviation; the assertion is that the difference of the means stays within two of them."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("lammps")

from silowf.runner import run_scene  # noqa: E402
from silowf.scene import scene_from_dict  # noqa: E402

pytestmark = [pytest.mark.engine, pytest.mark.slow]

SEEDS = (101, 202, 303, 404)
WINDOW = (20, 120)  # grains discharged: the flow rate is measured between these counts


def scene(engine: str, seed: int):
    # ci-spheres (300 spheres, μ = 0.5, silo 9 d*, orifice 5 d*), cut short after the flow window
    return scene_from_dict({
        "name": f"cmp-{engine}-{seed}", "engine": engine, "seed": seed,
        "silo": {"diameter": "9 d*", "orifice_diameter": "5 d*"},
        "grains": {"shape": "sphere", "diameter": "2.4 mm", "density": 1120, "count": 300},
        "contact": {"stiffness_factor": 2e4, "restitution": 0.9, "friction": 0.5},
        "time": {"dt_fraction": 0.05, "max_settle_time": 1.0, "max_discharge_time": 0.4, "clog_time": 0.4},
        "measure": ["discharge", "basal_force"]})


def flow_rate(run_dir) -> float:
    """Grains per second between WINDOW[0] and WINDOW[1] discharged grains (from dumps/timeseries.txt)."""
    ts = np.loadtxt(run_dir / "dumps" / "timeseries.txt", comments="#", ndmin=2)
    t, n = ts[:, 0], ts[:, 2]
    assert n[-1] >= WINDOW[1], f"{run_dir}: only {n[-1]:g} grains discharged"
    i0, i1 = int(np.argmax(n >= WINDOW[0])), int(np.argmax(n >= WINDOW[1]))
    return float((n[i1] - n[i0]) / (t[i1] - t[i0]))


def test_flow_rate_agrees_with_liggghts(tmp_path):
    rates = {}
    for engine in ("liggghts", "lammps"):
        rates[engine] = np.array([flow_rate(_run(tmp_path, engine, s)) for s in SEEDS])
    g, lmp = rates["liggghts"], rates["lammps"]
    spread = np.sqrt((g.var(ddof=1) + lmp.var(ddof=1)) / 2.0)  # one run's standard deviation
    diff = abs(g.mean() - lmp.mean())
    print(f"flow rate LIGGGHTS {g.mean():.1f} ± {g.std(ddof=1):.1f}, LAMMPS {lmp.mean():.1f} ± "
          f"{lmp.std(ddof=1):.1f} grains/s (difference {diff:.1f}, single-run spread {spread:.1f})")
    assert diff <= max(2.0 * spread, 0.03 * g.mean())


def _run(tmp_path, engine, seed):
    d = tmp_path / f"{engine}-{seed}"
    s = run_scene(scene(engine, seed), d, show_progress=False)
    assert s["status"] == "finished"
    return d
