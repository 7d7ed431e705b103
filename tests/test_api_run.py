"""The notebook handle of a run directory: ``silowf.run(scene, out) -> Run`` and ``silowf.open_run(dir) -> Run``.

A real run of the 20 spheres of ``rundirhelp.TINY`` on the reference engine (a few seconds), opened as a
:class:`silowf.Run`: its summary is ``summary.json``, its discharge table ``discharge.csv``, its frames (read one at
a time) those of :func:`silowf.read_trajectory`, and its fields hold the grains' mass in the silo. A folder that is
not a run directory is refused naming the file; an imported run (``silowf import`` of a foreign dump) opens too.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from rundirhelp import TINY  # noqa: E402
from test_import_cmd import D, RHO, _discharge_dump  # noqa: E402

import silowf  # noqa: E402
from silowf.cli import main  # noqa: E402
from silowf.errors import InputError  # noqa: E402
from silowf.rundir import DISCHARGE_CSV, FIELDS_H5, RESOLVED_NAME, SUMMARY, TRAJECTORY, RunStatus  # noqa: E402
from silowf.run_handle import FieldsRequest  # noqa: E402

#: the kernel width of the mass check [m]: d/8, so that the cut-off 4 w is the grain radius and no grain's kernel
#: reaches past the wall or the base it touches (with the default L/4 = d/4, 0.2 % spills out of the grid)
WIDTH_M = 0.3e-3


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> silowf.Run:
    run = silowf.run(silowf.scene_from_dict({**TINY, "engine": "reference"}), tmp_path_factory.mktemp("api") / "run")
    yield run
    run.close()


@pytest.mark.slow
def test_run_returns_the_run_and_open_run_reads_the_same(tiny_run):
    assert isinstance(tiny_run, silowf.Run)
    on_disk = json.loads((tiny_run.path / SUMMARY).read_text())
    again = silowf.open_run(tiny_run.path)
    for run in (tiny_run, again):
        assert run.summary.data == on_disk
        assert run.summary.status is RunStatus.FINISHED and run.summary.n_grains_inserted == 20
        assert run.summary.open_time_s == on_disk["open_time_s"] and run.summary.engine == "reference"
        assert not run.imported and run.resolved.scene_hash == on_disk["scene_hash"]
    assert str(tiny_run.path) in repr(again) and "finished" in repr(again) and TRAJECTORY in repr(again)


@pytest.mark.slow
def test_discharge_is_the_csv(tiny_run):
    table = tiny_run.discharge
    pd.testing.assert_frame_equal(table, pd.read_csv(tiny_run.path / DISCHARGE_CSV), check_dtype=False)
    assert table["discharged_mass_kg"].iloc[-1] > 0  # grains left the silo


@pytest.mark.slow
def test_frames_are_read_one_at_a_time_as_read_trajectory_reads_them(tiny_run):
    run = silowf.open_run(tiny_run.path)
    assert "frames" not in vars(run)  # nothing of trajectory.h5 read when opened
    tr = silowf.read_trajectory(run.path / TRAJECTORY)
    frames = run.frames
    assert len(frames) == tr.n_frames > 2 and frames.n_grains == tr.n_grains == 20
    np.testing.assert_array_equal(frames.times_s, tr.frames["time"])
    assert np.all(np.diff(frames.times_s) > 0)
    np.testing.assert_array_equal(frames.grains["mass"], tr.grains["mass"])
    for k in (0, tr.n_frames - 1):
        fr = frames[k]
        assert fr.index == k and fr.time_s == tr.frames["time"][k] and fr.step == tr.frames["step"][k]
        np.testing.assert_array_equal(fr.position, tr["position"][k])
        np.testing.assert_array_equal(fr.velocity, tr["velocity"][k])
        np.testing.assert_array_equal(fr.present, tr["present"][k])
        for name, rows in tr.frame_contacts(k).items():
            np.testing.assert_array_equal(fr.contacts[name], rows)
    np.testing.assert_array_equal(frames[-1].position, tr["position"][-1])
    assert [fr.index for fr in frames] == list(range(tr.n_frames))
    assert frames[-1].present.sum() < 20  # grains left through the orifice and are no longer in the frames
    with pytest.raises(IndexError):
        frames[tr.n_frames]
    run.close()
    with pytest.raises(ValueError, match="closed"):
        frames[0]


@pytest.mark.slow
def test_fields_hold_the_mass_in_the_silo_and_are_not_recomputed(tiny_run):
    t0 = float(tiny_run.frames.times_s[0])
    ds = tiny_run.fields(grid="rz", width_m=WIDTH_M, times_s=[t0])
    assert ds.sizes["time"] == 1 and float(ds.time[0]) == t0
    grid_kg = float((ds.density * ds.cell_volume).sum(("z", "r")).isel(time=0))
    fr = tiny_run.frames[0]
    inside = fr.present & (fr.position[:, 2] > tiny_run.resolved.silo.base_z_m)
    silo_kg = float(tiny_run.frames.grains["mass"][inside].sum())
    assert silo_kg > 0 and abs(grid_kg / silo_kg - 1) <= 1e-3
    h5 = tiny_run.path / FIELDS_H5
    made = h5.stat().st_mtime_ns
    again = tiny_run.fields(grid="rz", width_m=WIDTH_M, times_s=[t0 + 1e-6])  # the same nearest frame
    assert h5.stat().st_mtime_ns == made  # opened, not computed again
    np.testing.assert_array_equal(again.density.values, ds.density.values)
    times = tiny_run.frames.times_s
    assert FieldsRequest("rz", WIDTH_M, None, (t0,)).made(ds, times)
    for other in (FieldsRequest("xyz", WIDTH_M, None, (t0,)), FieldsRequest("rz", None, None, (t0,)),
                  FieldsRequest("rz", WIDTH_M, 2 * WIDTH_M, (t0,)), FieldsRequest("rz", WIDTH_M, None, (times[1],)),
                  FieldsRequest("rz", WIDTH_M, None, (t0, times[1])), FieldsRequest("rz", WIDTH_M, None, None),
                  FieldsRequest("rz", WIDTH_M, None, ((t0, times[1]),)),
                  FieldsRequest("rz", WIDTH_M, None, (t0,), kernel="lucy")):
        assert not other.made(ds, times), other


@pytest.mark.bad_input
def test_open_run_refuses_a_folder_that_is_not_a_run(tmp_path):
    with pytest.raises(InputError, match=rf"{SUMMARY}: no such file"):
        silowf.open_run(tmp_path)
    (tmp_path / SUMMARY).write_text('{"status": "finished", "wall_time_s": "long"')
    with pytest.raises(InputError, match=rf"{SUMMARY}: not a readable JSON file"):
        silowf.open_run(tmp_path)
    (tmp_path / SUMMARY).write_text('{"status": "finished", "wall_time_s": "long"}')
    with pytest.raises(InputError, match=rf"{SUMMARY}: field 'wall_time_s'"):
        silowf.open_run(tmp_path)
    with pytest.raises(InputError, match="not a folder"):
        silowf.open_run(tmp_path / SUMMARY)


@pytest.mark.bad_input
def test_a_run_without_trajectory_or_discharge_says_which_file_is_missing(tmp_path):
    (tmp_path / SUMMARY).write_text('{"status": "failed", "error": "engine stopped"}')
    run = silowf.open_run(tmp_path)
    assert run.summary.status is RunStatus.FAILED and run.summary.error == "engine stopped"
    for attr, message in (("frames", rf"{TRAJECTORY}: no such file .*silowf parse {re.escape(str(tmp_path))}"),
                          ("discharge", rf"{DISCHARGE_CSV}: no such file"),
                          ("resolved", rf"{RESOLVED_NAME}: no such file")):
        with pytest.raises(InputError, match=message):
            getattr(run, attr)


def test_an_imported_run_opens(tmp_path):
    dump = _discharge_dump(tmp_path / "dump.silo", n=100, frames=30)
    out = tmp_path / "imported"
    assert main([str(a) for a in ("import", dump, "-o", out, "--silo-diameter", "0.04", "--orifice-diameter",
                                  "0.01", "--orifice-height", "0", "--density", RHO, "--dt", "1e-5")]) == 0
    run = silowf.open_run(out)
    assert run.imported and run.resolved is None and run.summary.status is RunStatus.FINISHED
    assert run.summary.n_grains_inserted == 100 and "imported" in repr(run)
    m_grain = RHO * np.pi / 6 * D**3
    assert run.discharge["mass_in_silo_kg"].iloc[0] == pytest.approx(100 * m_grain, rel=1e-9)
    tr = silowf.read_trajectory(out / TRAJECTORY)
    assert len(run.frames) == 30
    np.testing.assert_array_equal(run.frames[-1].position, tr["position"][-1])
    assert np.all(np.diff(run.frames.times_s) > 0)
    run.close()
