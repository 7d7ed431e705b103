"""One package per engine (issue #20): the registry names every scene engine, no engine package imports
another's modules, and ``silowf render --engine`` asks that engine for its input."""

from __future__ import annotations

import ast
import json
import typing
from pathlib import Path

import pytest

from silowf.cli import main
from silowf.engines import ADAPTERS, get_engine
from silowf.errors import EngineNotAvailable
from silowf.rundir import DECK_NAME, LAMMPS_PLAN, RESOLVED_NAME
from silowf.scene import Scene

ROOT = Path(__file__).resolve().parents[1]
ENGINE_DIR = ROOT / "silowf" / "engines"
CI_SPHERES = ROOT / "campaigns" / "scenes" / "ci-spheres.yaml"  # engine: liggghts


def test_the_registry_names_every_scene_engine_and_each_adapter_its_own():
    """The scene's ``engine:`` accepts exactly the registered engines, each a package with its adapter."""
    assert typing.get_args(Scene.model_fields["engine"].annotation) == tuple(ADAPTERS)
    for name in ADAPTERS:
        assert (ENGINE_DIR / name / "__init__.py").is_file(), name
        try:
            eng = get_engine(name)
        except EngineNotAvailable:
            continue
        assert eng.name == name and type(eng).__name__.endswith("Adapter")


def _imported_modules(path: Path, package: str) -> set[str]:
    """Absolute names of the modules ``path`` (a module of ``package``) imports, anywhere in the file."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")
            if node.level:
                base = base[:len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.add(mod)
            out.update(f"{mod}.{a.name}" for a in node.names)
    return out


@pytest.mark.parametrize("engine", sorted(ADAPTERS))
def test_no_engine_package_imports_another(engine):
    others = [f"silowf.engines.{o}" for o in ADAPTERS if o != engine]
    for path in sorted((ENGINE_DIR / engine).glob("*.py")):
        package = f"silowf.engines.{engine}"  # relative imports of every module of the package resolve here
        bad = [m for m in _imported_modules(path, package) if any(m == o or m.startswith(o + ".") for o in others)]
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_render_engine_reference_writes_its_resolved_parameters_and_no_deck(tmp_path, capsys):
    out = tmp_path / "deck"
    assert main(["render", str(CI_SPHERES), "-o", str(out), "--engine", "reference"]) == 0
    assert f"reference input in {out}" in capsys.readouterr().out
    assert not (out / DECK_NAME).exists()
    res = json.loads((out / RESOLVED_NAME).read_text())
    assert res["scene"]["engine"] == "reference" and res["grains"]["representation"] == "sphere"
    assert res["deck"]["threads"] == 1 and res["deck"]["contact_model"] >= 2


def test_render_engine_lammps_writes_a_lammps_input(tmp_path, capsys):
    out = tmp_path / "deck"
    rc = main(["render", str(CI_SPHERES), "-o", str(out), "--engine", "lammps"])
    printed = capsys.readouterr()
    if rc == 3:  # EngineNotAvailable: no (complete) LAMMPS module here
        pytest.skip(printed.err.strip())
    assert rc == 0 and f"lammps input in {out}" in printed.out
    plan = json.loads((out / LAMMPS_PLAN).read_text())
    assert plan["n_grains"] == 300 and not plan["multisphere"]
    text = (out / DECK_NAME).read_text()
    assert "# @block" in text and "massflow/mesh" not in text  # LAMMPS commands, not LIGGGHTS'


def test_render_refuses_an_unknown_engine(tmp_path, capsys):
    out = tmp_path / "deck"
    assert main(["render", str(CI_SPHERES), "-o", str(out), "--engine", "fluent"]) == 2
    err = capsys.readouterr().err
    assert "--engine" in err and "'fluent'" in err and not out.exists()
