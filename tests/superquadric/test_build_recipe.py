"""The build recipe (without compiling): CLI verb, tools check, source checks, patches apply."""

from __future__ import annotations

import argparse
import hashlib

import pytest

from silowf.cachedir import CACHE_ENV
from silowf.engines.liggghts import build, runtime
from silowf.engines.cli import register
from silowf.errors import EngineNotAvailable, SilowfError


def _parser():
    p = argparse.ArgumentParser()
    register(p.add_subparsers(dest="cmd"))
    return p


def test_cli_verb():
    a = _parser().parse_args(["engines", "build-liggghts", "--superquadric", "--jobs", "3", "--prefix", "/x"])
    assert a.superquadric and a.jobs == 3 and a.prefix == "/x" and callable(a.func)
    with pytest.raises(SystemExit):
        _parser().parse_args(["engines", "build-liggghts"])  # --superquadric is required


def test_jobs_must_be_positive():
    a = _parser().parse_args(["engines", "build-liggghts", "--superquadric", "--jobs", "0"])
    with pytest.raises(SilowfError, match="--jobs"):
        a.func(a)


def test_only_silowf_contact_models():
    assert len(build.WHITELIST) == 4
    assert all(w.startswith("GRAN_MODEL(HOOKE_STIFFNESS, TANGENTIAL_") for w in build.WHITELIST)
    assert any("SURFACE_SUPERQUADRIC" in w for w in build.WHITELIST)


def test_patches_are_in_the_repository():
    names = [p.name for p in build.patch_files()]
    assert len(names) == 6 and names == sorted(names)
    assert len(build.recipe_hash()) == 16


def test_missing_tools_are_named_with_the_install_command(monkeypatch):
    monkeypatch.setattr(build, "missing_tools", lambda: {"mpicxx": "libopenmpi-dev"})
    monkeypatch.setattr(build, "_is_root", lambda: False)
    with pytest.raises(EngineNotAvailable, match="apt-get install -y --no-install-recommends libopenmpi-dev"):
        build.ensure_tools(install=True, log=lambda s: None)


def test_an_mpicxx_that_cannot_link_counts_as_missing(monkeypatch):
    # Debian's openmpi-bin has the mpicxx wrapper but not libopenmpi-dev's headers and libraries
    assert build.mpicxx_links("false") is False
    assert build.mpicxx_links("/nonexistent/mpicxx") is False
    monkeypatch.setattr(build, "mpicxx_links", lambda *a: False)
    monkeypatch.setattr(build.shutil, "which", lambda tool: f"/usr/bin/{tool}")
    assert build.missing_tools() == {"mpicxx": "libopenmpi-dev"}
    monkeypatch.setattr(build, "mpicxx_links", lambda *a: True)
    assert build.missing_tools() == {}


def test_wrong_source_tarball_is_refused(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    bad = tmp_path / build.ORIG_TARBALL
    bad.write_bytes(b"not liggghts")
    paths = build.BuildPaths(cache=build.cache_dir(), prefix=build.cache_dir())
    with pytest.raises(SilowfError, match="SHA-256"):
        build.fetch_source(paths, lambda s: None, bad)


def _cached_tarball():
    for p in (build.cache_dir() / "downloads" / build.ORIG_TARBALL,):
        if p.is_file() and hashlib.sha256(p.read_bytes()).hexdigest() == build.ORIG_SHA256:
            return p
    return None


def test_patches_apply_to_the_source(tmp_path):
    tarball = _cached_tarball()
    if tarball is None:
        pytest.skip("LIGGGHTS source tarball not cached (fetched by 'silowf engines build-liggghts --superquadric')")
    src = build.prepare_tree(tarball, tmp_path / "w", lambda s: None)
    assert (src / "style_contact_model.whitelist").read_text().splitlines() == build.WHITELIST
    user = (src / "MAKE" / "Makefile.user").read_text()
    assert 'USE_SUPERQUADRICS = "ON"' in user and 'USE_VTK = "OFF"' in user
    assert "HASH := \\#" in (src / "MAKE" / "Makefile.auto").read_text()
    assert "pack_sq_quat1" in (src / "compute_property_atom.cpp").read_text()


def test_registered_build_of_this_recipe_is_not_rebuilt(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    exe = build.cache_dir() / "bin" / "liggghts"
    exe.parent.mkdir(parents=True)
    exe.write_text("")
    runtime.registry_path().write_text(__import__("json").dumps(
        {"binary": str(exe.resolve()), "recipe": build.recipe_hash(), "superquadric": True, "make_wall_s": 1.0}))
    monkeypatch.setattr(build, "ensure_tools", lambda *a: pytest.fail("must not start a build"))
    assert build.build(log=lambda s: None)["recipe"] == build.recipe_hash()
    runtime.registry_path().write_text(__import__("json").dumps({"binary": str(exe), "recipe": "old"}))
    assert build.up_to_date() is None


@pytest.mark.bad_input
def test_a_users_binary_at_the_prefix_is_never_replaced(tmp_path, monkeypatch, capsys):
    """--prefix over a liggghts that silowf did not install: exit 2 before any build, the file untouched."""
    from refusal import assert_refused

    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    mine = tmp_path / "prefix" / "bin" / "liggghts"
    mine.parent.mkdir(parents=True)
    mine.write_text("#!/bin/sh\necho the user's own build\n")
    monkeypatch.setattr(build, "ensure_tools", lambda *a: pytest.fail("must not start a build"))
    assert_refused(["engines", "build-liggghts", "--superquadric", "--prefix", tmp_path / "prefix"],
                   "--prefix: ", capsys, watch=[tmp_path])


def test_prefix_check_allows_silowfs_own_binary(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    exe = tmp_path / "prefix" / "bin" / "liggghts"
    exe.parent.mkdir(parents=True)
    exe.write_text("")
    runtime.registry_path().parent.mkdir(parents=True)
    runtime.registry_path().write_text(__import__("json").dumps({"binary": str(exe), "recipe": "old"}))
    build.check_install_target(exe)  # registered: may be replaced by a rebuild
    runtime.registry_path().write_text(__import__("json").dumps({"binary": str(tmp_path / "other"), "recipe": "old"}))
    with pytest.raises(SilowfError, match="not installed by silowf"):
        build.check_install_target(exe)
