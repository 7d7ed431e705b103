"""Resume checks the outputs a run's ``measure`` promises (issue #19, defect 9): a finished run whose
trajectory or dumps were deleted is redone; a run that never promised them is not."""

from __future__ import annotations

import shutil

import pytest

from silowf.campaign import load_campaign, run_campaign
from silowf.campaign.store import Store, missing_outputs
from silowf.rundir import read_summary

from camphelp import FAKE_OPTIONS

MEASURES = """
    base: scenes/tiny.yaml
    grid:
      measure: [[discharge, basal_force, grains], [discharge], [discharge, contacts, wall_contacts]]
"""


def _run(c, out):
    return run_campaign(c, out, FAKE_OPTIONS)


@pytest.mark.slow
def test_deleted_trajectory_and_dumps_are_redone(write_campaign, tmp_path, monkeypatch):
    monkeypatch.setenv("FAKE_RUN_SLEEP", "0.05")
    c = load_campaign(write_campaign(MEASURES))
    out = tmp_path / "out"
    assert _run(c, out).ok
    grains, lean, contacts = (r.run_id for r in c.runs)
    store = Store(out)
    assert not (store.run_dir(lean) / "trajectory.h5").exists()  # measure [discharge]: never written
    started = {rid: read_summary(store.run_dir(rid))["started_unix"] for rid in (grains, lean, contacts)}

    (store.run_dir(grains) / "trajectory.h5").unlink()
    shutil.rmtree(store.run_dir(grains) / "dumps")
    (store.run_dir(contacts) / "dumps" / "wall_contacts.dump").unlink()
    st = store.states(c)
    assert st[grains].state == "interrupted" and "trajectory.h5" in st[grains].error
    assert "dumps/grains.dump" in st[grains].error
    assert st[contacts].state == "interrupted" and "dumps/wall_contacts.dump" in st[contacts].error
    assert st[lean].state == "finished"

    res = _run(c, out)
    assert sorted(res.finished_now) == sorted([grains, contacts]) and res.already == [lean]
    assert read_summary(store.run_dir(lean))["started_unix"] == started[lean]
    assert (store.run_dir(grains) / "trajectory.h5").is_file()
    assert all(s.state == "finished" for s in store.states(c).values())


def test_missing_outputs_follow_the_measure(tmp_path):
    d = tmp_path / "run"
    (d / "dumps").mkdir(parents=True)
    for f in ("summary.json", "scene.resolved.json", "discharge.csv"):
        (d / f).write_text("x")
    assert missing_outputs(d, ["discharge", "basal_force"]) == []
    assert missing_outputs(d, ["discharge", "grains"]) == ["trajectory.h5", "dumps/grains.dump"]
    (d / "trajectory.h5").write_text("x")
    (d / "dumps" / "bodies.dump").write_text("x")  # superquadric rods: bodies only
    assert missing_outputs(d, ["discharge", "grains"]) == []
    (d / "discharge.csv").unlink()
    assert missing_outputs(d, ["discharge"]) == ["discharge.csv"]
