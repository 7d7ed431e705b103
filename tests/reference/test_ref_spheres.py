"""Spheres in the reference engine (a spherocylinder of zero length): the head-on collision against the
spring–dashpot values and against LIGGGHTS with the same contact parameters, and a sphere silo through
``silowf run`` with the rods' opening, counting rule and grain dumps (docs/reference.md, "Spheres")."""

from __future__ import annotations

import json
import math
from dataclasses import astuple
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from silowf.engines.liggghts.collision import measure_collision
from silowf.reference.collision import measure_collision_reference
from silowf.reference.validation import band_flow_rate, t_interval, verdict, welch_difference
from silowf.engines.silo_plan import counter_height
from silowf.rundir import DISCHARGE_CSV, RESOLVED_NAME, SUMMARY, TRAJECTORY, read_summary
from silowf.scene import scene_from_dict

SPHERES = {"engine": "reference", "seed": 1001,
           "silo": {"diameter": "9 d*", "orifice_diameter": "5 d*"},
           "grains": {"shape": "sphere", "diameter": "2.4 mm", "density": 1120, "count": 250},
           "contact": {"stiffness_factor": 2.0e4, "restitution": 0.9, "friction": 0.5},
           "time": {"dt_fraction": 0.05, "max_settle_time": 1.0, "max_discharge_time": 3.0, "clog_time": 0.4,
                    "timeseries_interval": 0.002, "dump_interval": 0.05},
           "measure": ["discharge", "basal_force", "grains"]}


def sphere_scene(stiffness_factor: float = 2.0e4, restitution: float = 0.9):
    return scene_from_dict({**SPHERES, "contact": {**SPHERES["contact"], "stiffness_factor": stiffness_factor,
                                                   "restitution": restitution}})


@pytest.mark.parametrize("k", [2.0e4, 2.0e5])
@pytest.mark.parametrize("restitution", [0.9, 0.5])
@pytest.mark.parametrize("wall", [False, True], ids=["sphere-sphere", "sphere-wall"])
def test_head_on_gives_the_spring_dashpot_restitution_and_duration(k, restitution, wall):
    """e_n and t_c of the linear spring–dashpot (t_c = π √(m_eff/kn) √(1 + ln²e/π²), m_eff = m/2 or m against
    the plate) at dt = t_c/500: e within 3e-3 (measured 3e-5 below at e = 0.9, 1.4e-3 at 0.5), t_c within two steps above
    (the duration is counted in whole steps); a second vertex on the plate (2 kn) would give t_c/√2."""
    r = measure_collision_reference(sphere_scene(k, restitution), wall)
    assert r.restitution == pytest.approx(r.target_restitution, rel=3e-3)
    assert r.target_contact_time_s <= r.contact_time_s <= r.target_contact_time_s * (1 + 2 * 0.002)


@pytest.mark.engine
@pytest.mark.parametrize("dt_fraction", [0.002, 0.05], ids=["dt=t_c/500", "dt=t_c/20"])
@pytest.mark.parametrize("wall", [False, True], ids=["sphere-sphere", "sphere-wall"])
def test_head_on_matches_liggghts(tmp_path, dt_fraction, wall):
    """The same impact in LIGGGHTS (hooke/stiffness, tangential history; the silo deck's contact block): the same
    contact duration to the step and e_n within 1e-5 at dt = t_c/500 (measured ≤ 1.1e-6) and 2e-3 at the runs'
    t_c/20 (measured ≤ 1.0e-3: where the contact starts within a step differs between the engines)."""
    scene = sphere_scene()
    r = measure_collision_reference(scene, wall, dt_fraction=dt_fraction)
    lig = measure_collision(scene, tmp_path, wall, dt_fraction=dt_fraction)
    assert abs(r.restitution - lig.restitution) < (1e-5 if dt_fraction < 0.01 else 2e-3)
    assert r.contact_time_s == pytest.approx(lig.contact_time_s, rel=1e-9)


def test_engine_comparison_statistics():
    """Student-t and Welch intervals against the textbook values; the verdict's three outcomes."""
    ci = t_interval([1.0, 2.0, 3.0, 4.0])
    assert ci.value == 2.5 and ci.high - ci.value == pytest.approx(3.182446 * math.sqrt(5 / 12), rel=1e-6)
    d = welch_difference([10.0, 11.0, 12.0], [10.0, 10.5, 11.0])
    assert d.value == pytest.approx(0.5)
    # Welch–Satterthwaite: 2.941 degrees of freedom, t = 3.2188 (tables), half-width t √(1/3 + 0.25/3)
    assert d.high - d.value == pytest.approx(3.2188 * math.sqrt(1 / 3 + 0.25 / 3), rel=1e-4)
    assert verdict(type(d)(0.0, -5.0, 5.0, 8), 100.0) == "agree"
    assert verdict(type(d)(20.0, 12.0, 28.0, 8), 100.0) == "differ"
    assert verdict(type(d)(0.0, -15.0, 15.0, 8), 100.0) == "undetermined"


# ------------------------------------------------------------------------------------- end to end (silowf run)
@pytest.fixture(scope="module")
def sphere_run(tmp_path_factory):
    from silowf.runner import run_scene
    run_dir = tmp_path_factory.mktemp("ref-spheres")
    summary = run_scene(sphere_scene(), run_dir, show_progress=False)
    return run_dir, summary


@pytest.mark.slow
def test_sphere_run_has_the_rods_outputs_opening_and_counting(sphere_run):
    """Fill, settle with the plug in, plug removed at once, discharge: the run directory of a rod run; a grain
    is counted when its centre falls below counter_height(L, R_o) − 2 L with L = d (the rods' rule)."""
    from silowf.io import read_trajectory
    from silowf.reference import MODEL_REVISION
    run_dir, _ = sphere_run
    s = read_summary(run_dir)
    assert s["status"] == "finished" and s["engine"] == "reference"
    assert s["engine_version"].endswith(f"(contact model {int(MODEL_REVISION)})")
    for name in (SUMMARY, DISCHARGE_CSV, TRAJECTORY, RESOLVED_NAME):
        assert (run_dir / name).is_file(), name
    res = json.loads((run_dir / RESOLVED_NAME).read_text())
    d, R_o = res["grains"]["diameter_m"], res["silo"]["orifice_diameter_m"] / 2
    assert res["grains"]["representation"] == "sphere" and res["grains"]["length_m"] == d
    assert res["deck"]["counter_z_m"] == counter_height(d, R_o)
    z_count = counter_height(d, R_o) - 2 * d
    tr = read_trajectory(run_dir / TRAJECTORY, contacts=False)
    assert tr.shape == "sphere" and np.all(tr.grains["length"] == tr.grains["diameter"])
    present = tr["present"]
    z = tr["position"][..., 2]
    assert np.all(z[present] >= z_count)  # nobody below the counting plane is still in the silo
    assert present[-1].sum() == s["n_grains_left"]
    assert s["n_grains_discharged"] + s["n_grains_left"] == s["n_grains_inserted"] == 250
    assert s["n_grains_discharged"] > 100  # 5 d* flows
    df = pd.read_csv(run_dir / DISCHARGE_CSV)
    opened = df["t_since_open_s"] > 0
    assert df.loc[~opened, "discharged_mass_kg"].max() == 0  # nothing leaves before the plug goes
    assert df["discharged_mass_kg"].iloc[-1] == pytest.approx(s["n_grains_discharged"] * res["grains"]["mass_kg"],
                                                              rel=1e-9)


@pytest.mark.slow
def test_sphere_run_packs_and_flows_like_spheres(sphere_run, tmp_path):
    """Settled random packing of frictional spheres (μ = 0.5: 0.58–0.64, docs/results.md measures 0.611 in
    LIGGGHTS); the bed's load on the base below its weight (wall friction); a flow rate within a factor 2 of
    Beverloo's 0.58 ρ_b √g (D − 1.4 d)^{5/2} (C and k: the physics notes' sphere values; a 9 d* silo is narrow);
    the stagnant fraction of the fields computed from the grain dumps, between 0 and 1."""
    run_dir, _ = sphere_run
    s = read_summary(run_dir)
    res = json.loads((run_dir / RESOLVED_NAME).read_text())
    assert 0.58 <= s["packing_fraction_settled"] <= 0.64
    df = pd.read_csv(run_dir / DISCHARGE_CSV)
    before = df[df["t_since_open_s"] <= 0]
    weight = s["n_grains_inserted"] * res["grains"]["mass_kg"] * res["gravity_m_per_s2"]
    assert 0.3 * weight < before["basal_force_N"].iloc[-1] < weight
    d, D = res["grains"]["diameter_m"], res["silo"]["orifice_diameter_m"]
    rho_b = s["packing_fraction_settled"] * res["grains"]["density_kg_m3"]
    beverloo = 0.58 * rho_b * math.sqrt(9.81) * (D - 1.4 * d) ** 2.5 / res["grains"]["mass_kg"]
    q = band_flow_rate(run_dir, (0.1, 0.4))
    assert 0.5 * beverloo < q < 2.0 * beverloo
    from cg.run_fields import compute_run_fields
    from silowf.studies.silo_discharge.stagnant import stagnant_measures
    out = compute_run_fields(run_dir, out=tmp_path / "fields.h5", plot=False)
    measures = stagnant_measures(Path(out), D)
    assert measures and all(0.0 <= v <= 1.0 for m in measures.values() for v in astuple(m) if math.isfinite(v))
