"""A fast stand-in for silowf.runner.run_scene: writes a plausible finished run directory.

Behaviour (for tests):
- sleeps FAKE_RUN_SLEEP seconds (default 0.2) between 'running' and 'finished';
- writes the outputs the scene's ``measure`` promises (discharge.csv; for grains/contacts/wall_contacts a
  placeholder trajectory.h5 and dumps/<measurement>.dump), as silowf.campaign.store.RUN_OUTPUTS expects;
- contact.restitution == 0.55 → raises EngineError (an engine failure); == 0.56 → a Python crash;
- appends 'start <hash> <pid>' / 'done <hash> <pid>' lines to FAKE_RUN_LOG if set;
- writes the MPI launcher it would start an engine with ($SILOWF_MPI_LAUNCHER) into LAUNCHER_SEEN, if set.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from silowf import atomic
from silowf.errors import EngineError
from silowf.engines.silo_plan import resolved_record
from silowf.scene import resolve, scene_hash

SUMMARY = "summary.json"
LAUNCHER_SEEN = "fake-mpi-launcher.txt"  # in the run directory
DUMPED = ("grains", "contacts", "wall_contacts")  # measurements written as dumps/<name>.dump + trajectory.h5


def _log(event: str, h: str) -> None:
    path = os.environ.get("FAKE_RUN_LOG")
    if path:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        try:
            os.write(fd, f"{event} {h} {os.getpid()}\n".encode())
        finally:
            os.close(fd)


def fake_values(scene) -> dict:
    r = resolve(scene)
    x = r.silo.D_over_d_star
    ld = r.grains.aspect_ratio
    noise = 1.0 + 0.01 * ((scene.seed * 7919) % 13 - 6)
    initial = 10.0 * x ** 2.5 / ld * noise
    ratio = 1.0 + 0.1 * (ld - 1.0) * noise
    return {"initial": initial, "peak": initial * ratio, "ratio": ratio,
            "classification": "increasing" if ratio > 1.1 else "constant"}


def run_one(scene, run_dir, engine=None, ranks=1, overwrite=False, wall_time_limit_s=None, hang_timeout_s=600.0,
            show_progress=True):
    run_dir = Path(run_dir)
    h = scene_hash(scene)
    if run_dir.exists() and any(run_dir.iterdir()):
        if not overwrite:
            raise RuntimeError(f"{run_dir} not empty")
    run_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    summary = {"status": "running", "engine": "fake", "engine_version": "fake 1.0", "silowf_version": "0.1.0",
               "scene_name": scene.name, "scene_hash": h, "ranks": ranks, "started_unix": t0, "pid": os.getpid()}
    atomic.write_json(run_dir / SUMMARY, summary)
    _log("start", h)
    if os.environ.get("SILOWF_MPI_LAUNCHER"):
        atomic.write_text(run_dir / LAUNCHER_SEEN, os.environ["SILOWF_MPI_LAUNCHER"])
    time.sleep(float(os.environ.get("FAKE_RUN_SLEEP", "0.2")))
    if scene.contact.restitution == 0.55:
        summary.update(status="failed", error="liggghts failed: ERROR: fake engine failure (fakerun)")
        atomic.write_json(run_dir / SUMMARY, summary)
        raise EngineError("liggghts failed: ERROR: fake engine failure (fakerun)", engine_line="ERROR: fake")
    if scene.contact.restitution == 0.56:
        raise ZeroDivisionError("fake crash")
    import pandas as pd

    v = fake_values(scene)
    r = resolve(scene)
    t = np.linspace(0.0, 2.0, 101)
    m0 = 5.0
    m = m0 * (1 - t / 2.0)
    q = v["initial"] * (1 + (v["ratio"] - 1) * t / 2.0)
    df = pd.DataFrame({"time_s": t, "mass_in_silo_kg": m * 1e-3, "discharged_mass_kg": (m0 - m) * 1e-3,
                       "flow_rate_grains_per_s": q, "basal_force_N": 0.1 * m, "m_over_mDsilo": m,
                       "Fb_over_WDsilo": 0.2 + 0 * m, "edge_affected": 0})
    with atomic.atomic_path(run_dir / "discharge.csv") as tmp:
        df.to_csv(tmp, index=False)
    orifice = pd.DataFrame({"time_s": t, "mass_in_silo_kg": m * 1e-3, "phi": 0.5 + 0.1 * t,
                            "vz_m_per_s": -0.1 - 0.05 * t, "Ozz": 0.3 + 0 * t})
    with atomic.atomic_path(run_dir / "orifice_region.csv") as tmp:
        orifice.to_csv(tmp, index=False)
    atomic.write_json(run_dir / "scene.resolved.json", resolved_record(scene, {"engine": "fake"}).to_json_dict())
    dumps = [f"{m}.dump" for m in scene.measure if m in DUMPED]
    if dumps:
        (run_dir / "dumps").mkdir(exist_ok=True)
        for name in dumps:
            atomic.write_text(run_dir / "dumps" / name, "ITEM: TIMESTEP\n0\n")
        atomic.write_text(run_dir / "trajectory.h5", "placeholder (fakerun)\n")
    summary.update(status="finished", finished_unix=time.time(), wall_time_s=time.time() - t0,
                   cpu_time_s=0.01 * ranks, n_grains_inserted=r.grains.count,
                   n_grains_discharged=r.grains.count, end_reason="empty", clogged=False,
                   initial_flow_rate_grains_per_s=v["initial"], peak_flow_rate_grains_per_s=v["peak"],
                   flow_rate_ratio=v["ratio"], flow_rate_classification=v["classification"],
                   classification_reliable=True, packing_fraction_settled=0.6 - 0.01 * r.grains.aspect_ratio,
                   t_open_s=0.5, t_end_s=1.5)
    atomic.write_json(run_dir / SUMMARY, summary)
    _log("done", h)
    return summary
