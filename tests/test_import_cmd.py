"""``silowf import``: a run directory from dumps silowf did not write, then ``fields --grid rz`` and ``report``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from foreign_dumps import write_dump  # noqa: E402
from refusal import assert_refused  # noqa: E402

from silowf.cli import main as _main  # noqa: E402
from silowf.rundir import DISCHARGE_CSV, MARKER, RESOLVED_NAME, SUMMARY, TRAJECTORY  # noqa: E402

D, RHO, RATE = 0.002, 2500.0, 400.0  # grain diameter [m], density [kg/m^3], grains leaving per second


def _discharge_dump(path: Path, n: int = 400, frames: int = 60, dt_frame: float = 0.01) -> Path:
    """A column of n grains above z = 0 whose lowest grains leave (fall below z = 0) at RATE grains/s:
    the mass above the orifice plane falls linearly; ids and columns in LAMMPS order, SI units."""
    rng = np.random.default_rng(1)
    z0 = np.sort(rng.uniform(0.001, 0.1, n))
    xy = rng.uniform(-0.01, 0.01, (n, 2))
    out = []
    for k in range(frames):
        gone = min(n, int(RATE * k * dt_frame))
        z = z0.copy()
        z[:gone] = -0.05  # below the orifice plane
        cols = {"id": np.arange(1, n + 1), "type": np.ones(n), "x": xy[:, 0], "y": xy[:, 1], "z": z,
                "vx": np.zeros(n), "vy": np.zeros(n), "vz": np.full(n, -0.5), "radius": np.full(n, D / 2)}
        out.append((1000 * k, cols))
    return write_dump(path, out, ["id", "type", "x", "y", "z", "vx", "vy", "vz", "radius"],
                      np.array([[-0.02, 0.02], [-0.02, 0.02], [-0.1, 0.2]]), units="si")


def main(argv):
    return _main([str(a) for a in argv])


@pytest.mark.slow
def test_import_makes_a_run_that_fields_and_report_read(tmp_path):
    dump = _discharge_dump(tmp_path / "dump.silo")
    run = tmp_path / "run"
    assert main(["import", dump, "-o", run, "--silo-diameter", "0.04", "--orifice-diameter", "0.01",
                 "--orifice-height", "0", "--density", str(RHO), "--dt", "1e-5"]) == 0
    names = {p.name for p in run.iterdir()}
    assert {MARKER, TRAJECTORY, RESOLVED_NAME, DISCHARGE_CSV, SUMMARY} <= names
    table = pd.read_csv(run / DISCHARGE_CSV)
    m_grain = RHO * np.pi / 6 * D**3
    steady = table[table["steady"] == 1]
    # the discharge curve of the frames: a constant flow of RATE grains/s (paper's smoothing)
    assert np.median(steady["flow_rate_grains_per_s"]) == pytest.approx(RATE, rel=0.05)
    assert table["mass_in_silo_kg"].iloc[0] == pytest.approx(400 * m_grain, rel=1e-9)
    summary = json.loads((run / SUMMARY).read_text())
    assert summary["initial_flow_rate_grains_per_s"] == pytest.approx(RATE, rel=0.1)
    assert main(["fields", run, "--grid", "rz", "--times", "0.1", "--width", "0.002"]) == 0
    assert (run / "fields.h5").is_file()
    assert main(["report", run]) == 0


def test_import_refuses_bad_silo_and_a_used_folder(tmp_path, capsys):
    dump = _discharge_dump(tmp_path / "dump.silo", frames=8)
    assert_refused(["import", dump, "-o", tmp_path / "r", "--silo-diameter", "0.01", "--orifice-diameter",
                    "0.02", "--density", str(RHO), "--dt", "1e-5"], "--orifice-diameter", capsys, watch=[tmp_path])
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("not silowf's")
    assert_refused(["import", dump, "-o", other, "--silo-diameter", "0.04", "--orifice-diameter", "0.01",
                    "--density", str(RHO), "--dt", "1e-5"], str(other), capsys, watch=[tmp_path])
    assert_refused(["import", dump, "-o", tmp_path / "r2", "--silo-diameter", "0.04", "--orifice-diameter",
                    "0.01", "--density", str(RHO)], "--dt", capsys, watch=[tmp_path])


def test_import_takes_the_discharge_curve_from_a_time_series(tmp_path, capsys):
    dump = _discharge_dump(tmp_path / "dump.silo", frames=12)
    m_grain = RHO * np.pi / 6 * D**3
    t = np.arange(0.0, 0.5, 0.001)
    ts = tmp_path / "ts.txt"
    ts.write_text("# time_s discharged_mass_kg basal_force_N\n"
                  + "".join(f"{float(a)!r} {float(min(400, 300.0 * a) * m_grain)!r} 0.1\n" for a in t))
    run = tmp_path / "run"
    assert main(["import", dump, "-o", run, "--silo-diameter", "0.04", "--orifice-diameter", "0.01",
                 "--density", str(RHO), "--dt", "1e-5", "--timeseries", ts]) == 0
    table = pd.read_csv(run / DISCHARGE_CSV)
    assert len(table) == t.size  # the time series' samples, not the 12 frames
    steady = table[table["steady"] == 1]
    assert np.median(steady["flow_rate_grains_per_s"]) == pytest.approx(300.0, rel=0.02)
    assert_refused(["fields", run, "--dt", "1e-5"], "--dt applies to dump files", capsys, watch=[run])
    bad = tmp_path / "bad.txt"
    bad.write_text("# t m\n0 0\n1 1\n")
    assert_refused(["import", dump, "-o", tmp_path / "r3", "--silo-diameter", "0.04", "--orifice-diameter",
                    "0.01", "--density", str(RHO), "--dt", "1e-5", "--timeseries", bad], "no column time_s",
                   capsys, watch=[tmp_path])
