"""OVITO itself (its Python module: ``pip install ovito``, the ``ovito`` extra) opens the particles that
``silowf export`` wrote, headless, detecting the format on its own.

The run is the export tests' tiny real run (20 exact rods on the reference engine, 6 frames, grains leaving
through the orifice). Asserted per frame of ``particles.pvd``: OVITO's time, one particle per *present*
grain, its identifier and position (bit for bit), radius and mass under OVITO's own property names (OVITO
holds them in single precision), and the rods' orientation (``axis``, ``quaternion`` rotating e_x onto it)
bit for bit against ``trajectory.h5``.
"""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from exporthelp import quaternion_rotates_ex

from silowf.cli import main
from silowf.rundir import TRAJECTORY

ovito_io = pytest.importorskip("ovito.io", reason="OVITO's Python module is not installed (pip install ovito)")

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def exported(rod_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("ovito") / "vis"
    assert main(["export", str(rod_run), "-o", str(out), "--format", "vtp"]) == 0
    return out


@pytest.fixture(scope="module")
def traj(rod_run):
    with h5py.File(rod_run / TRAJECTORY, "r") as f:
        return {k.split("/")[-1]: f[k][()] for k in ("grains/id", "grains/diameter", "grains/mass", "frames/time",
                                                     "frames/present", "frames/position", "frames/axis",
                                                     "frames/quaternion")}


def test_ovito_plays_the_collection_frame_by_frame(exported, traj):
    pipeline = ovito_io.import_file(str(exported / "particles.pvd"))  # no input_format: OVITO detects it
    n_frames = traj["time"].size
    assert pipeline.source.num_frames == n_frames
    counts = []
    for k in range(n_frames):
        data = pipeline.compute(k)
        keep = traj["present"][k]
        p = data.particles
        counts.append(p.count)
        assert p.count == keep.sum()
        assert data.attributes["Time"] == traj["time"][k]
        np.testing.assert_array_equal(p["Particle Identifier"], traj["id"][keep])
        np.testing.assert_array_equal(p.positions, traj["position"][k][keep])
        # OVITO keeps its standard Radius and Mass properties in single precision
        np.testing.assert_allclose(p["Radius"], traj["diameter"][keep] / 2.0, rtol=1e-7)
        np.testing.assert_allclose(p["Mass"], traj["mass"][keep], rtol=1e-7)
        np.testing.assert_array_equal(p["axis"], traj["axis"][k][keep])
        np.testing.assert_array_equal(p["quaternion"], traj["quaternion"][k][keep])
        np.testing.assert_allclose(quaternion_rotates_ex(np.asarray(p["quaternion"])), p["axis"], atol=1e-9)
    assert counts[-1] < counts[0]  # grains left through the orifice: fewer particles, none at NaN


def test_ovito_opens_one_frame_file(exported, traj):
    last = sorted((exported / "particles").glob("frame_*.vtp"))[-1]
    data = ovito_io.import_file(str(last)).compute(0)
    keep = traj["present"][-1]
    np.testing.assert_array_equal(data.particles.positions, traj["position"][-1][keep])
