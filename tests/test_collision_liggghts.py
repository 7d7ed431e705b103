"""What the deck's contact model does in the real LIGGGHTS: head-on e_n and contact time."""

from __future__ import annotations

import pytest

from silowf.engines.liggghts.collision import measure_collision
from silowf.scene import load_scene, scene_from_dict

pytestmark = pytest.mark.engine


@pytest.mark.parametrize("scene_name", ["ci-spheres", "ci-rods"])
@pytest.mark.parametrize("wall", [False, True], ids=["grain-grain", "grain-wall"])
def test_restitution_and_contact_time(tmp_path, scene_path, scene_name, wall):
    scene = load_scene(scene_path(scene_name))
    r = measure_collision(scene, tmp_path, wall=wall)
    assert r.restitution == pytest.approx(r.target_restitution, rel=1e-2)
    assert r.contact_time_s == pytest.approx(r.target_contact_time_s, rel=2e-2)


def test_other_restitution_and_paper_stiffness(tmp_path):
    scene = scene_from_dict({"grains": {"count": 10}, "contact": {"restitution": 0.5, "stiffness_factor": 2e5}})
    r = measure_collision(scene, tmp_path, wall=False)
    assert r.restitution == pytest.approx(0.5, rel=1e-2)
    assert r.contact_time_s == pytest.approx(r.target_contact_time_s, rel=2e-2)
