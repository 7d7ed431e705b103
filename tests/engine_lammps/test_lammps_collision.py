"""What the LAMMPS input's contact model does: head-on e_n and contact time, measured by the real engine.

Same targets as the LIGGGHTS test: e_n within 1 %, contact time within 2 % of t_c (m_eff = m/2 for two
grains, m for a grain on the base plate or the orifice rim).
"""

from __future__ import annotations

import pytest

pytest.importorskip("lammps")

from silowf.engines.lammps.collision import measure_collision  # noqa: E402
from silowf.scene import load_scene, scene_from_dict  # noqa: E402


@pytest.mark.parametrize("scene_name", ["ci-spheres", "ci-rods"])
@pytest.mark.parametrize("target", ["grain–grain", "grain–wall"])
def test_restitution_and_contact_time(tmp_path, scene_path, scene_name, target):
    scene = load_scene(scene_path(scene_name))
    r = measure_collision(scene, tmp_path, target=target)
    assert r.restitution == pytest.approx(r.target_restitution, rel=1e-2)
    assert r.contact_time_s == pytest.approx(r.target_contact_time_s, rel=2e-2)


def test_orifice_rim_contact(tmp_path, scene_path):
    """The rim line contact (silowf's callback) obeys the same law as LAMMPS' own walls."""
    scene = load_scene(scene_path("ci-spheres"))
    rim = measure_collision(scene, tmp_path / "rim", target="sphere–rim")
    wall = measure_collision(scene, tmp_path / "wall", target="grain–wall")
    assert rim.restitution == pytest.approx(rim.target_restitution, rel=1e-2)
    assert rim.contact_time_s == pytest.approx(rim.target_contact_time_s, rel=2e-2)
    assert rim.restitution == pytest.approx(wall.restitution, rel=1e-6)
    assert rim.contact_time_s == pytest.approx(wall.contact_time_s, rel=1e-6)


def test_other_restitution_and_paper_stiffness(tmp_path):
    scene = scene_from_dict({"engine": "lammps", "grains": {"count": 10},
                             "contact": {"restitution": 0.5, "stiffness_factor": 2e5}})
    r = measure_collision(scene, tmp_path, target="grain–grain")
    assert r.restitution == pytest.approx(0.5, rel=1e-2)
    assert r.contact_time_s == pytest.approx(r.target_contact_time_s, rel=2e-2)


@pytest.mark.parametrize("incidence", [10.0, pytest.param(30.0, marks=pytest.mark.slow),
                                       pytest.param(60.0, marks=pytest.mark.slow)])
def test_oblique_rim_impact_matches_the_plate(tmp_path, scene_path, incidence):
    """Friction of the rim callback (history, Coulomb limit, torque) against LAMMPS' own region wall: a
    sphere hitting the rim along the rim (tangent y) and the plate (tangent x) at the same incidence
    leaves with the same normal, tangential and angular velocity (to the rim's curvature, ≈ 1 %)."""
    from silowf.engines.lammps.collision import run_collision

    scene = load_scene(scene_path("ci-spheres"))
    rim = run_collision(scene, tmp_path / "rim", target="sphere–rim", incidence_deg=incidence)[-1, 1:]
    plate = run_collision(scene, tmp_path / "plate", target="grain–wall", incidence_deg=incidence)[-1, 1:]
    assert rim[0] == pytest.approx(plate[0], rel=0.01)  # normal rebound
    assert rim[1] == pytest.approx(plate[1], rel=0.03)  # tangential velocity after
    assert rim[2] == pytest.approx(plate[2], rel=0.01)  # spin about n × t
    assert plate[2] > 0  # friction spun it up
