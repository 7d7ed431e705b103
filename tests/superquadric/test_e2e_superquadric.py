"""End to end on the superquadric LIGGGHTS: ~100 superquadric rods fill, settle, open and discharge.

One run (module fixture, a few CPU-minutes: superquadric–mesh contacts are expensive). The engine-level
checks read the dumps directly; the HDF5 checks read the per-particle ``bodies.dump`` back as the grains.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from sqhelpers import superquadric_scene

from silowf.errors import SilowfError
from silowf.io.dumps import DumpReader, read_timeseries
from silowf.engines.columns import BODY_COLUMNS
from silowf.rundir import is_finished
from silowf.runner import run_scene
from silowf.scene import scene_from_dict

pytestmark = pytest.mark.engine

N_RODS = 100


def e2e_scene():
    data = superquadric_scene(count=N_RODS).model_dump(mode="json")
    data["name"] = "sq-e2e"
    data["silo"].update(diameter="10 d*", orifice_diameter="6 d*")
    data["contact"].update(stiffness_factor=5e3)
    data["time"].update(dt_fraction=0.06, max_settle_time=0.6, max_discharge_time=1.5, clog_time=0.15,
                        dump_interval=0.02, settle_ke_per_grain=3e-3)
    data["measure"] = ["discharge", "basal_force", "grains", "contacts", "wall_contacts"]
    return scene_from_dict(data)


@pytest.fixture(scope="module")
def sq_run(sq_binary, tmp_path_factory):
    scene = e2e_scene()
    run_dir = tmp_path_factory.mktemp("sq-e2e")
    try:
        summary, error = run_scene(scene, run_dir, show_progress=False), None
    except (SilowfError, KeyError) as e:  # a parser without superquadric bodies fails in postprocess
        summary, error = json.loads((run_dir / "summary.json").read_text()), e
    return scene, run_dir, summary, error


def _bodies(run_dir):
    cols = json.loads((run_dir / "dumps" / "columns.json").read_text())["bodies"]
    with DumpReader(run_dir / "dumps" / "bodies.dump", cols) as rd:
        return list(rd.frames())


def test_engine_finished_and_grains_are_conserved(sq_run):
    scene, run_dir, summary, _ = sq_run
    log = (run_dir / "engine.log").read_text()
    assert "SILOWF_DONE" in log and "ERROR" not in log
    assert "atom_style      superquadric" in (run_dir / "in.silo").read_text()
    ts = read_timeseries(run_dir / "dumps" / "timeseries.txt")
    assert ts["n_atoms"][0] == N_RODS                          # one atom per rod
    m_p = json.loads((run_dir / "scene.resolved.json").read_text())["grains"]["mass_kg"]
    out = ts["discharged_count"][-1]
    assert out == pytest.approx(round(out)) and round(out) + ts["n_atoms"][-1] == N_RODS
    assert ts["discharged_mass_kg"][-1] == pytest.approx(round(out) * m_p, rel=1e-5)
    assert round(out) > 0.3 * N_RODS
    opened = np.flatnonzero(ts["discharged_mass_kg"] > 0)[0]
    assert ts["basal_force_N"][max(0, opened - 5)] > 0.1 * N_RODS * m_p * 9.8  # the bed rested on the base


def test_bodies_dump_has_centre_axis_quaternion_omega(sq_run):
    scene, run_dir, _, _ = sq_run
    frames = _bodies(run_dir)
    assert len(frames) >= 2 and frames[0].n == N_RODS
    for fr in frames:
        assert fr.names == BODY_COLUMNS
        ax, q = fr.columns(("ax", "ay", "az")), fr.columns(("qw", "qx", "qy", "qz"))
        assert np.allclose(np.linalg.norm(ax, axis=1), 1.0, atol=1e-4)
        assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-4)
        w, x, y, z = q.T
        ex = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)], 1)
        assert np.allclose(ex, ax, atol=1e-4)                   # q rotates e_x onto the axis
    f0 = frames[0]
    res = json.loads((run_dir / "scene.resolved.json").read_text())
    r = np.hypot(f0["x"], f0["y"])
    assert r.max() < res["silo"]["diameter_m"] / 2 and f0["z"].min() > 0.0
    # settled: lying rods (|a_z| small on average), nearly at rest
    assert np.mean(np.abs(f0["az"])) < 0.6
    assert np.abs(f0.columns(("vx", "vy", "vz"))).max() < 0.05


def test_trajectory_hdf5_layout(sq_run):
    scene, run_dir, summary, error = sq_run
    assert error is None, f"the run failed: {type(error).__name__}: {error}"
    from silowf.io import read_trajectory
    assert is_finished(run_dir) and summary["n_grains_inserted"] == N_RODS
    assert summary["n_grains_inserted"] == summary["n_grains_discharged"] + summary["n_grains_left"]
    tr = read_trajectory(run_dir / "trajectory.h5")
    assert tr.n_grains == N_RODS and tr.shape == "rod"
    for key in ("position", "velocity", "angular_velocity", "axis", "quaternion", "present"):
        assert key in tr, key
    a = tr["axis"][0][tr["present"][0]]
    assert np.allclose(np.linalg.norm(a, axis=1), 1.0)
    assert 0.3 < summary["packing_fraction_settled"] < 0.75
    assert math.isfinite(summary["initial_flow_rate_grains_per_s"])
