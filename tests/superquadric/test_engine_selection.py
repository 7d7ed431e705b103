"""Which binary a scene gets, and what a superquadric scene says without the build."""

from __future__ import annotations

import json
import os
import shutil
import stat

import pytest
from sqhelpers import superquadric_scene

from silowf.cachedir import CACHE_ENV
from silowf.engines import doctor
from silowf.engines.liggghts import LiggghtsAdapter, runtime
from silowf.errors import EngineNotAvailable


@pytest.fixture
def empty_cache(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.delenv(runtime.SUPERQUADRIC_ENV, raising=False)
    return tmp_path / "cache"


def _fake_binary(path, atom_styles="sphere superquadric"):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("#!/bin/sh\necho 'LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, compiled by test)'\n"
                    f"echo '* Atom styles:'\necho ''\necho '{atom_styles}'\n")
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return path


def test_cache_and_registry_paths(empty_cache):
    assert runtime.cache_dir() == empty_cache / "liggghts-superquadric"
    assert runtime.registry_path() == empty_cache / "liggghts-superquadric" / "build.json"
    assert runtime.superquadric_binary() is None


def test_registered_build_is_chosen_for_superquadric_scenes_only(empty_cache, monkeypatch):
    exe = _fake_binary(runtime.cache_dir() / "bin" / "liggghts")
    runtime.registry_path().write_text(json.dumps({"binary": str(exe), "superquadric": True}))
    assert runtime.superquadric_binary() == str(exe.resolve())
    assert runtime.find_binary("superquadric") == str(exe.resolve())
    monkeypatch.setenv(runtime.BINARY_ENV, "/bin/true")
    assert runtime.find_binary() == "/usr/bin/true" or runtime.find_binary().endswith("true")
    assert runtime.find_binary("multisphere") == runtime.find_binary()
    runtime.check_scene_supported("rod", "superquadric")  # the fake build lists atom_style superquadric
    entry = doctor._superquadric_entry()
    assert entry["binary"] == str(exe.resolve()) and entry["superquadric"]
    assert "Atom styles: superquadric" not in entry["missing_styles"]


def test_environment_override(empty_cache, tmp_path, monkeypatch):
    exe = _fake_binary(tmp_path / "other" / "lmp")
    monkeypatch.setenv(runtime.SUPERQUADRIC_ENV, str(exe))
    assert runtime.superquadric_binary() == str(exe.resolve())


@pytest.mark.skipif(shutil.which("liggghts") is None, reason="LIGGGHTS binary not installed (apt-get install liggghts)")
def test_without_the_build_validation_names_the_command(empty_cache, monkeypatch):
    monkeypatch.delenv(runtime.BINARY_ENV, raising=False)
    if runtime.info().has_superquadric:
        pytest.skip("the default liggghts already has superquadrics")
    with pytest.raises(EngineNotAvailable) as e:
        LiggghtsAdapter().check(superquadric_scene(), 1)
    assert "silowf engines build-liggghts --superquadric" in str(e.value)
    r = doctor.report()
    assert "silowf engines build-liggghts --superquadric" in r["liggghts_superquadric"]["error"]
    assert r["liggghts"]["binary"] == runtime.find_binary()


def test_engine_runs_the_binary_it_checked(empty_cache):
    exe = _fake_binary(runtime.cache_dir() / "bin" / "liggghts")
    runtime.registry_path().write_text(json.dumps({"binary": str(exe), "superquadric": True}))
    eng = LiggghtsAdapter()
    eng.check(superquadric_scene(), 1)
    assert eng.binary == str(exe.resolve())
    assert str(exe.resolve()) in runtime.command(runtime.cache_dir() / "in.silo", 1, eng.binary)
    assert os.path.basename(eng.version()) == "LIGGGHTS-PUBLIC 3.8.0"
