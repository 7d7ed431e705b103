"""Fixtures of the export tests: a tiny real run of the reference engine (20 exact rods: axes, quaternions,
grains leaving through the orifice) with its (r, z) and Cartesian fields, and the trimmed real LIGGGHTS sphere
run of ``tests/data`` converted by ``silowf parse``."""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import pytest
from exporthelp import DATA, RZ_FIELDS, TINY_RODS, XYZ_FIELDS

from silowf.cli import main
from silowf.rundir import TRAJECTORY


@pytest.fixture(scope="session")
def rod_run(tmp_path_factory) -> Path:
    """The finished run directory, with the fields files ``rz.h5`` ((r, z), 2 snapshots) and ``xyz.h5`` (Cartesian)."""
    from cg.run_fields import compute_run_fields
    from silowf.runner import run_scene
    from silowf.scene import scene_from_dict

    run = tmp_path_factory.mktemp("export") / "rods"
    run_scene(scene_from_dict(TINY_RODS), run, show_progress=False)
    with h5py.File(run / TRAJECTORY, "r") as f:
        t = f["frames/time"][()]
    times = [float(t[0]), float(t[len(t) // 2])]
    compute_run_fields(run, out=run / RZ_FIELDS, grid="rz", spacing=1.2e-3, times=times, plot=False)
    compute_run_fields(run, out=run / XYZ_FIELDS, grid="xyz", spacing=2.4e-3, times=times[:1], plot=False)
    return run


@pytest.fixture(scope="session")
def sphere_trajectory(tmp_path_factory) -> Path:
    """``trajectory.h5`` of the trimmed LIGGGHTS sphere run (300 spheres, 2 frames), made by ``silowf parse``."""
    run = tmp_path_factory.mktemp("export") / "spheres"
    shutil.copytree(DATA / "spheres", run)
    assert main(["parse", str(run)]) == 0
    return run / TRAJECTORY
