"""``silowf examples -o DIR``: the shipped example scenes and campaigns, and the data the wheel carries."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml
from refusal import assert_refused

from silowf import resources
from silowf.campaign.spec import load_campaign
from silowf.cli import main
from silowf.scene import load_scene

ROOT = Path(__file__).resolve().parent.parent
#: every campaign and scene of the repository is an example the package ships
CAMPAIGNS = tuple(sorted(p.stem for p in (ROOT / "campaigns").glob("*.yaml")))
SCENES = tuple(sorted(p.stem for p in (ROOT / "campaigns" / "scenes").glob("*.yaml")))


def test_examples_writes_loadable_scenes_and_valid_campaigns(tmp_path, capsys):
    out = tmp_path / "ex"
    assert main(["examples", "-o", str(out)]) == 0
    assert f"{len(CAMPAIGNS) + len(SCENES)} example files written" in capsys.readouterr().out
    got = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert got == sorted([f"{c}.yaml" for c in CAMPAIGNS] + [f"scenes/{s}.yaml" for s in SCENES])
    for s in SCENES:
        assert load_scene(out / "scenes" / f"{s}.yaml").name == s
        assert (out / "scenes" / f"{s}.yaml").read_bytes() == (ROOT / "campaigns/scenes" / f"{s}.yaml").read_bytes()
    for c in CAMPAIGNS:  # each campaign's base scene is found beside it, in DIR/scenes
        assert load_campaign(out / f"{c}.yaml").runs, c


def test_examples_into_an_existing_empty_folder(tmp_path):
    assert main(["examples", "-o", str(tmp_path)]) == 0
    assert (tmp_path / "scenes" / "ci-spheres.yaml").is_file()


@pytest.mark.bad_input
def test_examples_refuses_a_non_empty_folder(tmp_path, capsys):
    (tmp_path / "ci.yaml").write_text("mine\n")
    assert_refused(["examples", "-o", tmp_path], "not empty", capsys, watch=[tmp_path])
    assert (tmp_path / "ci.yaml").read_text() == "mine\n"


@pytest.mark.bad_input
def test_examples_refuses_a_file(tmp_path, capsys):
    f = tmp_path / "ex"
    f.write_text("x")
    assert_refused(["examples", "-o", f], "not a folder", capsys, watch=[tmp_path])


def test_resources_find_templates_patches_and_examples():
    assert (resources.templates_dir() / "liggghts" / "deck.in.j2").is_file()
    assert (resources.templates_dir() / "lammps" / "silo.in.j2").is_file()
    assert sorted(p.name for p in resources.patches_dir().glob("*.patch"))
    assert (resources.examples_dir() / "scenes" / "ci-rods.yaml").is_file()


def test_wheel_carries_every_example_and_the_patches():
    """pyproject's wheel.force-include names every campaign and the scene and patch folders."""
    tomllib = pytest.importorskip("tomllib")  # Python ≥ 3.11
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())
    fi = conf["tool"]["scikit-build"]["wheel"]["force-include"]
    for c in sorted((ROOT / "campaigns").glob("*.yaml")):
        assert fi.get(f"campaigns/{c.name}") == f"silowf/_data/examples/{c.name}", c.name
    assert fi["campaigns/scenes"] == "silowf/_data/examples/scenes"
    assert fi["scripts/liggghts-patches"] == "silowf/_data/liggghts-patches"
    # the templates travel through CMake's install(DIRECTORY templates/ DESTINATION silowf/templates)
    assert re.search(r"install\(DIRECTORY templates/ DESTINATION silowf/templates\)",
                     (ROOT / "CMakeLists.txt").read_text())


def test_readme_ci_rods_block_is_the_shipped_file():
    text = (ROOT / "README.md").read_text()
    block = next(b for b in re.findall(r"```yaml\n(.*?)```", text, re.S) if "name: ci-rods" in b)
    assert yaml.safe_load(block) == yaml.safe_load((ROOT / "campaigns/scenes/ci-rods.yaml").read_text())
