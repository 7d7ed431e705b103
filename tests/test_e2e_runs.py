"""End to end on the real engines: spheres and rods fill, settle, open and discharge.

LIGGGHTS runs spheres and multisphere rods; the reference spherocylinder step runs the same rod scene with
exact spherocylinders and must satisfy the same run-directory contract and physics checks.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from silowf.io import read_timeseries
from silowf.rundir import is_finished
from silowf.runner import run_scene
from silowf.scene import load_scene, scene_from_dict

pytestmark = pytest.mark.engine

CSV_COLUMNS = ["time_s", "mass_in_silo_kg", "discharged_mass_kg", "flow_rate_grains_per_s", "basal_force_N",
               "m_over_mDsilo", "Fb_over_WDsilo"]
SUMMARY_KEYS = ["status", "engine", "scene_hash", "n_grains_inserted", "n_grains_discharged", "n_grains_left",
                "m_Dsilo_kg", "W_Dsilo_N", "initial_flow_rate_grains_per_s", "peak_flow_rate_grains_per_s",
                "packing_fraction_settled", "wall_time_s", "engine_version", "silowf_version"]


@pytest.fixture(scope="module", params=[("ci-spheres", "liggghts"), ("ci-rods", "liggghts"),
                                        ("ci-rods", "reference")], ids=lambda p: "-".join(p))
def finished_run(request, tmp_path_factory):
    from tests.conftest import SCENES
    name, engine = request.param
    scene = load_scene(SCENES / f"{name}.yaml")
    run_dir = tmp_path_factory.mktemp(f"{name}-{engine}")
    summary = run_scene(scene, run_dir, engine=engine, show_progress=False)
    return scene, run_dir, summary


def test_run_directory_contract(finished_run):
    scene, run_dir, summary = finished_run
    assert is_finished(run_dir)
    on_disk = json.loads((run_dir / "summary.json").read_text())
    assert on_disk["status"] == "finished"
    for key in SUMMARY_KEYS:
        assert key in on_disk, key
    df = pd.read_csv(run_dir / "discharge.csv")
    assert list(df.columns[:len(CSV_COLUMNS)]) == CSV_COLUMNS
    for f in ("scene.yaml", "scene.resolved.json", "engine.log", "trajectory.h5"):
        assert (run_dir / f).is_file(), f
    assert (run_dir / "in.silo").is_file() == (summary["engine"] == "liggghts")
    assert on_disk["engine"] == yaml_engine(run_dir)
    if on_disk["engine"] == "reference":  # the contact model's revision is part of the run's provenance
        from silowf.reference import MODEL_REVISION
        assert on_disk["engine_version"].endswith(f"(contact model {MODEL_REVISION})")


def yaml_engine(run_dir):
    import yaml
    return yaml.safe_load((run_dir / "scene.yaml").read_text())["engine"]


def test_grains_are_conserved(finished_run):
    scene, run_dir, s = finished_run
    assert s["n_grains_inserted"] == scene.grains.count
    assert s["n_grains_inserted"] == s["n_grains_discharged"] + s["n_grains_left"]
    assert s["n_grains_discharged"] > 0.5 * s["n_grains_inserted"]
    assert s["end_reason"] in ("empty", "residual_heap")
    ts = read_timeseries(run_dir / "dumps" / "timeseries.txt")
    m_p = json.loads((run_dir / "scene.resolved.json").read_text())["grains"]["mass_kg"]
    # the discharged mass counted at the orifice equals the grains that left times the grain mass
    assert ts["discharged_mass_kg"][-1] == pytest.approx(s["n_grains_discharged"] * m_p, rel=1e-6)


def test_orifice_opens_only_after_settling(finished_run):
    scene, run_dir, s = finished_run
    ts = read_timeseries(run_dir / "dumps" / "timeseries.txt")
    before = ts["time_s"] < s["open_time_s"]
    assert before.sum() > 10
    assert np.all(ts["discharged_mass_kg"][before] == 0.0)
    res = json.loads((run_dir / "scene.resolved.json").read_text())
    g = res["grains"]
    threshold = scene.time.settle_ke_per_grain * g["mass_kg"] * 9.8 * g["diameter_m"] * g["count"]
    at_open = np.searchsorted(ts["time_s"], s["open_time_s"]) - 1
    assert ts["ke_J"][at_open] < 2 * threshold   # settled (sampling lags the check by < one chunk)
    assert ts["ke_J"][:before.sum()].max() > 100 * threshold  # and it really was moving before


def test_basal_force_is_below_the_column_weight(finished_run):
    scene, run_dir, s = finished_run
    ts = read_timeseries(run_dir / "dumps" / "timeseries.txt")
    res = json.loads((run_dir / "scene.resolved.json").read_text())
    weight = s["n_grains_inserted"] * res["grains"]["mass_kg"] * 9.8
    before = (ts["time_s"] < s["open_time_s"]) & (ts["time_s"] > s["open_time_s"] - 0.02)
    fb = ts["basal_force_N"][before].mean()
    # the plate (without the plug) carries part of the weight; walls carry some (Janssen)
    assert 0.2 * weight < fb < weight


def test_summary_matches_discharge_csv(finished_run):
    scene, run_dir, s = finished_run
    df = pd.read_csv(run_dir / "discharge.csv")
    assert df["discharged_mass_kg"].iloc[-1] == pytest.approx(
        s["n_grains_discharged"] * json.loads((run_dir / "scene.resolved.json").read_text())["grains"]["mass_kg"],
        rel=1e-6)
    total = df["mass_in_silo_kg"] + df["discharged_mass_kg"]
    assert np.allclose(total, total.iloc[0], rtol=1e-9)
    assert s["peak_flow_rate_grains_per_s"] >= s["initial_flow_rate_grains_per_s"] > 0
    assert 0.35 < s["packing_fraction_settled"] < 0.7


def test_larger_orifice_discharges_faster(tmp_path, scene_path):
    rates = []
    for k, D in enumerate(("5.5 d*", "7.5 d*")):
        data = load_scene(scene_path("ci-spheres")).model_dump(mode="json")
        data["silo"]["orifice_diameter"] = D
        data["silo"]["diameter"] = "11 d*"
        data["grains"]["count"] = 250
        data["measure"] = ["discharge"]
        run_scene(scene_from_dict(data), tmp_path / f"o{k}", show_progress=False)
        ts = read_timeseries(tmp_path / f"o{k}" / "dumps" / "timeseries.txt")
        m, t = ts["discharged_mass_kg"], ts["time_s"]
        lo, hi = np.searchsorted(m, 0.2 * m[-1]), np.searchsorted(m, 0.6 * m[-1])
        rates.append((m[hi] - m[lo]) / (t[hi] - t[lo]))  # mean rate over the middle of the discharge
    # Beverloo: W ∝ (D − 1.4 d)^2.5 → ratio ≈ 2.3 for these orifices; require a clear increase
    assert rates[1] > 1.5 * rates[0]


@pytest.mark.mpi
def test_two_mpi_ranks(tmp_path, scene_path):
    # the same sphere scene on 2 LIGGGHTS ranks (processors 2 1 1): a real MPI run, grains conserved
    scene = load_scene(scene_path("ci-spheres"))
    s = run_scene(scene, tmp_path / "np2", ranks=2, show_progress=False)
    assert "2 by 1 by 1 MPI processor grid" in (tmp_path / "np2" / "engine.log").read_text()
    assert s["ranks"] == 2 and s["n_grains_inserted"] == s["n_grains_discharged"] + s["n_grains_left"] == 300
    assert s["n_grains_discharged"] > 150
