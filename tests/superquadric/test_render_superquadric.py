"""Superquadric rod decks: the blocks they get, the dump the parser reads, and nothing else changes."""

from __future__ import annotations

import json

import pytest
from sqhelpers import superquadric_scene

from silowf.engines.columns import BODY_COLUMNS, CONTACT_COLUMNS
from silowf.engines.liggghts.deck import deck_context, render_deck
from silowf.scene import load_scene
from silowf.engines.liggghts.superquadric import DUMP_FIELDS, superquadric_rod


def test_deck_blocks(tmp_path):
    scene = superquadric_scene()
    plan = render_deck(scene, tmp_path / "d")
    text = plan.deck.read_text()
    assert "atom_style      superquadric\n" in text
    assert text.count("surface superquadric") == 3          # pair + cylinder wall + mesh wall
    assert "fix             integrate all nve/superquadric integration_scheme 1" in text
    assert "particletemplate/superquadric" in text and "fix             integrate all multisphere" not in text
    assert "multisphere property" not in text
    assert " orientation random " in text
    g = plan.resolved.grains
    sq = superquadric_rod(g.diameter_m, g.length_m, g.density_kg_m3)
    assert f"shape constant {sq.half_axes[0]!r} {sq.half_axes[1]!r} {sq.half_axes[2]!r}" in text
    assert f"blockiness constant {sq.blockiness[0]!r} 2.0" in text
    assert f"density constant {sq.engine_density!r}" in text and sq.blockiness[0] == 3.0  # L/d = 2
    assert sq.engine_density * sq.volume == pytest.approx(g.mass_kg, rel=1e-12)
    # one row per rod, in the multisphere bodies' column order, named by columns.json
    dump = next(ln for ln in text.splitlines() if ln.startswith("dump            bodies"))
    assert dump.split()[6:] == DUMP_FIELDS and len(DUMP_FIELDS) == len(BODY_COLUMNS)
    assert "dump            grains" not in text
    cols = json.loads((tmp_path / "d" / "dumps" / "columns.json").read_text())
    assert cols["bodies"] == BODY_COLUMNS and cols["contacts"] == CONTACT_COLUMNS
    # the runner counts grains as atoms / atoms per grain: one atom per superquadric rod (the file's
    # grains.spheres_per_rod), whatever the scene's multisphere count
    assert plan.resolved.atoms_per_grain == 1
    assert plan.resolved.grains.spheres_per_rod == scene.grains.spheres_per_rod == 3
    assert json.loads((tmp_path / "d" / "scene.resolved.json").read_text())["grains"]["spheres_per_rod"] == 1
    assert plan.resolved.deck["superquadric"]["blockiness"] == list(sq.blockiness)


def test_contact_parameters_are_the_multisphere_ones():
    sq = deck_context(superquadric_scene())
    ms = deck_context(load_scene("campaigns/scenes/ci-rods.yaml"))
    for key in ("kn", "kt", "gamman_gg", "gamman_gw", "mu", "mu_w", "dt", "mass", "density"):
        assert sq[key] == ms[key], key
    assert sq["contact_model"] == ms["contact_model"] + " surface superquadric"


@pytest.mark.parametrize("name", ["ci-spheres", "ci-rods", "demo-rods"])
def test_other_decks_have_no_superquadric_text(tmp_path, name):
    text = render_deck(load_scene(f"campaigns/scenes/{name}.yaml"), tmp_path / name).deck.read_text()
    assert "superquadric" not in text
    assert "atom_style      sphere\n" in text
