"""The multisphere deck's contact model on superquadric rods, in the real engine: e_n within 1 %, t_c within 2 %."""

from __future__ import annotations

import pytest
from sqhelpers import superquadric_scene
from silowf.engines.liggghts.collision import measure_collision

pytestmark = pytest.mark.engine


@pytest.mark.parametrize("wall", [False, True], ids=["grain-grain", "grain-wall"])
@pytest.mark.parametrize("restitution,stiffness", [(0.9, 2e4), (0.5, 2e5)], ids=["ci", "paper-k-e0.5"])
def test_restitution_and_contact_time(tmp_path, sq_binary, wall, restitution, stiffness):
    scene = superquadric_scene()
    data = scene.model_dump(mode="json")
    data["contact"].update(restitution=restitution, stiffness_factor=stiffness)
    from silowf.scene import scene_from_dict
    scene = scene_from_dict(data)
    r = measure_collision(scene, tmp_path, wall=wall)  # picks the superquadric build
    assert r.restitution == pytest.approx(r.target_restitution, rel=1e-2)
    assert r.contact_time_s == pytest.approx(r.target_contact_time_s, rel=2e-2)
