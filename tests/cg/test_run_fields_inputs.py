"""``silowf fields`` on valid inputs after the input checks (issue #19-6), and its snapshots: bed fractions
that are never reached are flagged, snapshots are in time order (issue #21-5)."""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

import cg.plot
from cg.grids import AxisymmetricGrid, fields_nbytes, nodes_for_spacing
from cg.run_fields import _bed_plan, compute_run_fields
from silowf.cli import main
from test_io import _synthetic_run

SPHERES = Path(__file__).resolve().parents[1] / "data" / "liggghts" / "spheres"


@pytest.fixture(scope="module")
def real_run(tmp_path_factory) -> Path:
    """The real LIGGGHTS spheres run, converted by ``silowf parse``."""
    run = tmp_path_factory.mktemp("real") / "spheres"
    shutil.copytree(SPHERES, run)
    assert main(["parse", str(run)]) == 0
    return run


def test_fields_of_a_real_trajectory(real_run, tmp_path, capsys):
    out = tmp_path / "f.h5"
    assert main(["fields", str(real_run), "-o", str(out), "--times", "0.1999,0.1953",
                 "--width", "0.0008", "--spacing", "0.0005"]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {out}"
    with h5py.File(out) as h5:
        assert list(h5.attrs["snapshots"]) == ["t_00", "t_01"]
        t = [h5[f"snapshots/{n}"].attrs["time_s"] for n in h5.attrs["snapshots"]]
        assert t[0] < t[1]  # stored in time order, whatever the order asked
        assert h5.attrs["width_m"] == 0.0008
        phi = h5["snapshots/t_00/packing_fraction"][()]
        assert 0.3 < np.nanmax(phi) < 1.0 and np.nanmin(phi) >= 0.0


class _Frames:
    def __init__(self, n):
        self.time = 0.1 * np.arange(n)


def test_bed_fractions_never_reached_are_flagged():
    heights = np.array([1.0, 0.9, 0.75, 0.62, 0.55, 0.5, 0.51])
    plan = _bed_plan(_Frames(len(heights)), heights, (0.8, 0.6, 0.4, 0.2))
    assert [p.frames[0] for p in plan] == [2, 3, 5, 5]  # nearest at the crossing; lowest bed if never
    assert [p.extra["bed_height_fraction_reached"] for p in plan] == [True, True, False, False]
    assert plan[0].title == "80 % bed, t = 0.20 s"
    assert plan[3].title == "20 % not reached: 50 % bed, t = 0.50 s"
    assert plan[3].extra["bed_height_fraction_shown"] == 0.5 and plan[3].extra["bed_height_fraction"] == 0.2


def test_figure_titles_say_the_fraction_was_not_reached(tmp_path, monkeypatch):
    # the synthetic bed only settles by ~2 %: none of 80/60/40/20 % is reached
    drawn = {}
    monkeypatch.setattr(cg.plot, "figure7", lambda snaps, titles, path, **style: drawn.update(titles=titles))
    run = _synthetic_run(tmp_path, rods=False)
    out = compute_run_fields(run, snapshot_fractions=(0.6, 0.2))
    assert [t.split(",")[0] for t in drawn["titles"]] == ["60 % not reached: 98 % bed",
                                                          "20 % not reached: 98 % bed"]
    with h5py.File(out) as h5:
        g = h5["snapshots/bed_20pct"]
        assert g.attrs["bed_height_fraction"] == 0.2 and not g.attrs["bed_height_fraction_reached"]


def test_memory_estimate():
    assert nodes_for_spacing((1.0, 0.5), 0.1) == 50
    assert nodes_for_spacing((1.0, 1.0, 1.0), 1e-300) == np.inf
    g = AxisymmetricGrid.from_spacing(0.05, -0.01, 0.1, 1e-3)
    assert nodes_for_spacing((0.05, 0.11), 1e-3) == g.shape[0] * g.shape[1]
    assert fields_nbytes(100, 2) == 8 * 100 * (2 * 57 + 96)
