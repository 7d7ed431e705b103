"""Decks contain exactly the effects a scene calls for, and nothing from the scene but numbers."""

from __future__ import annotations

import re

import pytest

from silowf.engines.liggghts.deck import deck_context, render_deck
from silowf.engines.silo_plan import engine_seeds
from silowf.scene import scene_from_dict

SPHERES = {"grains": {"shape": "sphere", "count": 50}, "silo": {"diameter": "10 d*", "orifice_diameter": "5 d*"}}
RODS = {"grains": {"shape": "rod", "aspect_ratio": 3, "spheres_per_rod": 4, "count": 50},
        "silo": {"diameter": "10 d*", "orifice_diameter": "5 d*"}}

#: Every command a silowf deck may use; anything else (shell, include, python, …) is a defect.
ALLOWED = {"units", "atom_style", "atom_modify", "boundary", "newton", "communicate", "processors", "region",
           "create_box", "neighbor", "neigh_modify", "timestep", "fix", "pair_style", "pair_coeff", "compute",
           "variable", "thermo_style", "thermo", "thermo_modify", "print", "run", "label", "if", "next", "jump",
           "dump", "dump_modify", "unfix"}


def deck(tmp_path, data, name="d"):
    plan = render_deck(scene_from_dict(data), tmp_path / name)
    return plan.deck.read_text(), plan


def commands(text):
    return [ln.split()[0] for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]


def test_spheres_with_discharge_only(tmp_path):
    text, _ = deck(tmp_path, {**SPHERES, "measure": ["discharge"]})
    assert "massflow/mesh" in text
    for absent in ("multisphere", "pair/gran/local", "wall/gran/local", "dump ", "mesh/surface/stress",
                   "orientation random"):
        assert absent not in text, absent
    assert "fix             integrate all nve/sphere" in text


def test_rods_use_multisphere_with_exact_mass_and_inertia(tmp_path):
    text, plan = deck(tmp_path, {**RODS, "measure": ["discharge", "grains"]})
    m = re.search(r"particletemplate/multisphere .* nspheres (\d+) .* spheres (.*) type 1 mass (\S+) "
                  r"inertia_tensor (\S+) 0.0 0.0 (\S+) 0.0 (\S+) use_density", text)
    assert m and int(m.group(1)) == 4
    vals = [float(x) for x in m.group(2).split()]
    xs, rs = vals[0::4], vals[3::4]
    g = plan.resolved.grains
    d, L = g.diameter_m, g.length_m
    # tip-to-tip length is kept: outermost sphere surfaces at ±L/2
    assert max(xs) + rs[-1] == pytest.approx(L / 2) and min(xs) - rs[0] == pytest.approx(-L / 2)
    assert all(r == pytest.approx(d / 2) for r in rs)
    assert float(m.group(3)) == pytest.approx(g.mass_kg, rel=1e-12)
    assert float(m.group(5)) == float(m.group(6)) > float(m.group(4))  # I⊥ = I⊥ > I∥
    assert "fix             integrate all multisphere" in text
    assert "compute         body_quat all multisphere property quat" in text
    assert "dump            bodies all local" in text
    assert "pair/gran/local" not in text  # no contacts asked for


def test_contacts_and_wall_contacts_only_when_asked(tmp_path):
    text, _ = deck(tmp_path, {**RODS, "measure": ["discharge", "contacts", "wall_contacts"]})
    assert "compute         contacts all pair/gran/local pos id force contactPoint ms_id" in text
    assert "compute         wall_contacts all wall/gran/local pos id force" in text
    assert "dump            contacts all local" in text and "dump            wall_contacts all local" in text
    assert "dump            grains" not in text and "dump            bodies" not in text


def test_frictionless_has_no_tangential_history(tmp_path):
    text, _ = deck(tmp_path, {**SPHERES, "contact": {"friction": 0.0, "wall_friction": 0.0}})
    assert "tangential history" not in text and "tangential no_history" in text
    assert "coefficientFriction" not in text and "property/global kt" not in text
    text_f, _ = deck(tmp_path, SPHERES, name="f")
    assert "tangential history" in text_f and "coefficientFriction" in text_f


def test_basal_force_uses_stress_mesh_only_when_asked(tmp_path):
    text, _ = deck(tmp_path, {**SPHERES, "measure": ["discharge", "basal_force"]})
    assert "plate all mesh/surface/stress" in text and "f_plate[3]" in text


def test_contact_numbers_reach_the_deck(tmp_path):
    text, plan = deck(tmp_path, SPHERES)
    c = plan.resolved.contact
    kn_line = next(ln for ln in text.splitlines() if "property/global kn" in ln)
    assert [float(x) for x in kn_line.split()[-4:]] == [c.kn_N_per_m] * 4
    gn_line = next(ln for ln in text.splitlines() if "property/global gamman" in ln)
    gg, gw1, gw2, ww = (float(x) for x in gn_line.split()[-4:])
    assert gg == c.gamman_grain_grain_per_s and gw1 == gw2 == c.gamman_grain_wall_per_s
    dt_line = next(ln for ln in text.splitlines() if ln.startswith("timestep"))
    assert float(dt_line.split()[1]) == plan.resolved.time.dt_s


def test_only_known_commands_and_no_scene_text(tmp_path):
    data = {**RODS, "name": "evil-name.shell", "measure": ["discharge", "basal_force", "grains", "contacts",
                                                           "wall_contacts"]}
    text, _ = deck(tmp_path, data)
    assert set(commands(text)) <= ALLOWED
    assert "evil-name" not in text
    # if/then payloads are commands too
    for payload in re.findall(r'then "([^"]+)"', text):
        assert payload.split()[0] in ALLOWED


@pytest.mark.parametrize("bad", [
    {"name": "x\nshell touch /tmp/pwned"},
    {"seed": "1; shell ls"},
    {"grains": {"count": 50, "density": "1120\nshell ls"}},
    {"silo": {"diameter": "0.1\ninclude /etc/passwd", "orifice_diameter": 0.03}},
])
@pytest.mark.bad_input
def test_hostile_values_are_rejected_before_rendering(bad):
    from silowf.errors import InputError
    data = {**SPHERES, **bad}
    if "grains" in bad:
        data["grains"] = {**SPHERES["grains"], **bad["grains"]}
    with pytest.raises(InputError):
        scene_from_dict(data)


def test_seeds_are_distinct_primes_and_deterministic():
    a = engine_seeds(1, 5)
    assert a == engine_seeds(1, 5) and len(set(a)) == 5
    assert all(n > 10000 and all(n % k for k in range(2, int(n ** 0.5) + 1)) for n in a)
    assert engine_seeds(2, 3) != a[:3]


def test_meshes_close_the_base(tmp_path):
    _, plan = deck(tmp_path, SPHERES)
    from numpy import array
    ctx = deck_context(scene_from_dict(SPHERES))
    verts = array([[float(v) for v in ln.split()[1:]] for ln in
                   (plan.directory / "meshes" / "plate.stl").read_text().splitlines() if "vertex" in ln])
    r = (verts[:, 0] ** 2 + verts[:, 1] ** 2) ** 0.5
    assert r.min() == pytest.approx(ctx["orifice_radius"]) and r.max() > ctx["silo_radius"]
    assert abs(verts[:, 2]).max() == 0.0


def test_plug_fills_the_orifice_below_the_plate(tmp_path):
    _, plan = deck(tmp_path, SPHERES)
    from numpy import array
    ctx = deck_context(scene_from_dict(SPHERES))
    verts = array([[float(v) for v in ln.split()[1:]] for ln in
                   (plan.directory / "meshes" / "plug.stl").read_text().splitlines() if "vertex" in ln])
    r = (verts[:, 0] ** 2 + verts[:, 1] ** 2) ** 0.5
    d = plan.resolved.grains.diameter_m
    # same rim as the plate (no overlap ring where a grain would touch both meshes) and a little lower
    assert r.max() == pytest.approx(ctx["orifice_radius"])
    assert -0.05 * d < verts[:, 2].max() == verts[:, 2].min() < 0.0
