"""Bad inputs of ``silowf fields``, ``silowf report`` and ``silowf parse`` (issue #19 defects 6 and 12).

Every case is built from real LIGGGHTS output (tests/data/liggghts/spheres, converted by ``silowf parse``;
the discharge.csv written by the analysis from the same run's time series) and damaged in one way.  Each
must be refused by the contract of ``tests/refusal.py``: exit status 2, one ``silowf: error:`` line naming
the file or option and what was expected, no traceback, and the run directory left as it was.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest

from refusal import assert_refused
from silowf.cli import main

pytestmark = pytest.mark.bad_input

SPHERES = Path(__file__).resolve().parents[1] / "data" / "liggghts" / "spheres"


# ---------------------------------------------------------------- real inputs, made once
@pytest.fixture(scope="module")
def parsed(tmp_path_factory) -> Path:
    """The real spheres run converted by ``silowf parse`` (read-only: tests copy it)."""
    run = tmp_path_factory.mktemp("parsed") / "spheres"
    shutil.copytree(SPHERES, run)
    assert main(["parse", str(run)]) == 0
    return run


@pytest.fixture
def fields_run(parsed, tmp_path) -> Path:
    """A run directory for ``silowf fields``: the real scene.resolved.json and trajectory.h5."""
    run = tmp_path / "run"
    run.mkdir()
    for name in ("scene.resolved.json", "trajectory.h5"):
        shutil.copy2(parsed / name, run / name)
    return run


@pytest.fixture(scope="module")
def discharge_table(parsed) -> pd.DataFrame:
    """discharge.csv of the real run: the analysis of its dumps/timeseries.txt."""
    from silowf import discharge as D
    from silowf.io import read_timeseries

    ts = pd.DataFrame(read_timeseries(parsed / "dumps" / "timeseries.txt"))
    res = json.loads((parsed / "scene.resolved.json").read_text())
    g = res["grains"]
    r = D.analyse(ts, g["mass_kg"], 1e-3, 1e-2, total_mass=g["count"] * g["mass_kg"])
    return r.table


@pytest.fixture
def report_run(discharge_table, tmp_path) -> Path:
    from silowf.discharge import write_discharge_csv

    run = tmp_path / "run"
    write_discharge_csv(discharge_table, run / "discharge.csv")
    shutil.copy2(SPHERES / "scene.resolved.json", run / "scene.resolved.json")
    return run


def refuse_fields(run: Path, fragment: str, capsys, *options) -> str:
    return assert_refused(["fields", run, *options], fragment, capsys, watch=[run])


# ---------------------------------------------------------------- trajectory.h5 crafted
def _edit(path: Path, fn) -> None:
    with h5py.File(path, "r+") as h5:
        fn(h5)


def _replace(h5, name, data=None, **kw):
    del h5[name]
    h5.create_dataset(name, data=data, **kw)


def _no_frames(h):
    for k in list(h["frames"]):
        ds = h[f"frames/{k}"]
        _replace(h, f"frames/{k}", shape=(0,) + ds.shape[1:], dtype=ds.dtype)
    del h["contacts"]


H5_CASES = {
    "format-wrong": (lambda h: h.attrs.__setitem__("format", "silowf-fields"),
                     "not a silowf trajectory (attribute format = 'silowf-fields'"),
    "format-missing": (lambda h: h.attrs.__delitem__("format"), "not a silowf trajectory"),
    "format-version-99": (lambda h: h.attrs.__setitem__("format_version", 99), "format_version 99"),
    "format-version-0": (lambda h: h.attrs.__setitem__("format_version", 0), "format_version 0"),
    "format-version-string": (lambda h: h.attrs.__setitem__("format_version", "1"), "format_version '1'"),
    "format-version-missing": (lambda h: h.attrs.__delitem__("format_version"), "format_version None"),
    "no-frames-group": (lambda h: h.__delitem__("frames"), "no /frames group"),
    "frames-is-dataset": (lambda h: (h.__delitem__("frames"), h.create_dataset("frames", data=1)),
                          "no /frames group"),
    "no-grains-group": (lambda h: h.__delitem__("grains"), "no /grains group"),
    "no-position": (lambda h: h.__delitem__("frames/position"), "/frames/position is missing"),
    "no-present": (lambda h: h.__delitem__("frames/present"), "/frames/present is missing"),
    "no-mass": (lambda h: h.__delitem__("grains/mass"), "/grains/mass is missing"),
    "no-contact-offset": (lambda h: h.__delitem__("contacts/offset"), "/contacts/offset is missing"),
    "position-strings": (lambda h: _replace(h, "frames/position",
                                            np.full(h["frames/position"].shape, b"1.0", "S4")),
                         "/frames/position has dtype |S4, expected float"),
    "step-float": (lambda h: _replace(h, "frames/step", h["frames/step"][()].astype(float)),
                   "/frames/step has dtype float64, expected integer"),
    "present-float": (lambda h: _replace(h, "frames/present", h["frames/present"][()].astype(float)),
                      "/frames/present has dtype float64, expected bool"),
    "position-huge-declared": (lambda h: _replace(h, "frames/position", shape=(10**6, 10**5, 3),
                                                  dtype="f8", chunks=(1, 1000, 3)),
                               "/frames/position has shape (1000000, 100000, 3), inconsistent"),
    "position-rank-2": (lambda h: _replace(h, "frames/position", h["frames/position"][()][:, :, 0]),
                        "/frames/position has shape (2, 300), expected (F, N, 3)"),
    "velocity-extra-grain": (lambda h: _replace(h, "frames/velocity", np.zeros((2, 301, 3))),
                             "/frames/velocity has shape (2, 301, 3), inconsistent"),
    "mass-extra-grain": (lambda h: _replace(h, "grains/mass", np.ones(301)),
                         "/grains/mass has shape (301,), inconsistent"),
    "quaternion-3": (lambda h: h.create_dataset("frames/quaternion", data=np.zeros((2, 300, 3))),
                     "/frames/quaternion has shape (2, 300, 3), inconsistent"),
    "offset-length": (lambda h: _replace(h, "contacts/offset", h["contacts/offset"][()][:-1]),
                      "/contacts/offset has shape (2,), inconsistent"),
    "offset-end": (lambda h: h["contacts/offset"].__setitem__(-1, 5), "/contacts/offset must rise"),
    "contact-grain-out-of-range": (lambda h: h["contacts/j"].__setitem__(-1, 300),  # in the last frame
                                   "/contacts/i or j of frame 1 is not a grain row"),
    "step-repeated": (lambda h: h["frames/step"].__setitem__(1, h["frames/step"][0]),
                      "/frames/step is not increasing (frame 1"),
    "no-frames": (lambda h: _no_frames(h), "no frames (nothing to coarse-grain)"),
    "mass-nan": (lambda h: h["grains/mass"].__setitem__(3, np.nan), "/grains/mass must be finite and > 0"),
    "volume-zero": (lambda h: h["grains/volume"].__setitem__(0, 0.0), "/grains/volume must be finite and > 0"),
}


@pytest.mark.parametrize("case", sorted(H5_CASES))
def test_fields_refuses_crafted_trajectory(case, fields_run, capsys):
    edit, fragment = H5_CASES[case]
    traj = fields_run / "trajectory.h5"
    _edit(traj, edit)
    msg = refuse_fields(fields_run, fragment, capsys)
    assert str(traj) in msg


FILE_CASES = {
    "random-bytes": (lambda p: p.write_bytes(np.random.default_rng(1).bytes(4096)), "not a readable HDF5 file"),
    "empty": (lambda p: p.write_bytes(b""), "not a readable HDF5 file"),
    "truncated": (lambda p: p.write_bytes(p.read_bytes()[:1000]), "not a readable HDF5 file"),
    "text": (lambda p: p.write_text("ITEM: TIMESTEP\n0\n"), "not a readable HDF5 file"),
    "directory": (lambda p: (p.unlink(), p.mkdir()), "not a regular file"),
    "symlink-loop": (lambda p: (p.unlink(), p.symlink_to(p.name)), "cannot read the trajectory: Too many levels"),
}


@pytest.mark.parametrize("case", sorted(FILE_CASES))
def test_fields_refuses_unreadable_trajectory(case, fields_run, capsys):
    make, fragment = FILE_CASES[case]
    traj = fields_run / "trajectory.h5"
    make(traj)
    msg = refuse_fields(fields_run, fragment, capsys)
    assert str(traj) in msg


def test_fields_refuses_missing_trajectory_and_run(fields_run, tmp_path, capsys):
    (fields_run / "trajectory.h5").unlink()
    refuse_fields(fields_run, "has no trajectory.h5 (run 'silowf parse", capsys)
    assert_refused(["fields", tmp_path / "nowhere"], "is not a run directory", capsys, watch=[tmp_path])


# ---------------------------------------------------------------- scene.resolved.json
def _scene_edit(fn):
    def edit(p: Path):
        d = json.loads(p.read_text())
        fn(d)
        p.write_text(json.dumps(d))
    return edit


SCENE_CASES = {
    "silo-is-5": (lambda p: p.write_text('{"silo": 5}'), "'silo' must be an object"),
    "a-list": (lambda p: p.write_text("[1, 2]"), "'silo' must be an object"),
    "not-json": (lambda p: p.write_text("{silo: "), "not valid JSON"),
    "binary": (lambda p: p.write_bytes(b"\xff\xfe\x00garbage"), "not a text file"),
    "no-diameter": (_scene_edit(lambda d: d["silo"].pop("diameter_m")), "silo.diameter_m is missing"),
    "diameter-string": (_scene_edit(lambda d: d["silo"].__setitem__("diameter_m", "0.02")),
                        "silo.diameter_m = \"0.02\", expected a finite length > 0 in m"),
    "diameter-negative": (_scene_edit(lambda d: d["silo"].__setitem__("diameter_m", -0.02)),
                          "silo.diameter_m = -0.02"),
    "diameter-bool": (_scene_edit(lambda d: d["silo"].__setitem__("diameter_m", True)), "silo.diameter_m = true"),
    "orifice-wider": (_scene_edit(lambda d: d["silo"].__setitem__("orifice_diameter_m", 1.0)),
                      "silo.orifice_diameter_m = 1 exceeds silo.diameter_m"),
    "base-nan": (lambda p: p.write_text(p.read_text().replace('"base_z_m": 0.0', '"base_z_m": NaN')),
                 "silo.base_z_m = NaN, expected a finite length in m"),
    "height-zero": (_scene_edit(lambda d: d["silo"].__setitem__("height_m", 0)), "silo.height_m = 0"),
    "grains-string": (_scene_edit(lambda d: d.__setitem__("grains", "rods")), "'grains' must be an object"),
    "missing": (lambda p: p.unlink(), "no such file"),
    "directory": (lambda p: (p.unlink(), p.mkdir()), "cannot read the resolved scene"),
}


@pytest.mark.parametrize("case", sorted(SCENE_CASES))
def test_fields_refuses_bad_resolved_scene(case, fields_run, capsys):
    make, fragment = SCENE_CASES[case]
    scene = fields_run / "scene.resolved.json"
    make(scene)
    msg = refuse_fields(fields_run, fragment, capsys)
    assert str(scene) in msg


# ---------------------------------------------------------------- options
OPTION_CASES = {
    "times-abc": (["--times", "abc"], "argument --times: 'abc': expected comma-separated finite times"),
    "times-nan-inf": (["--times", "nan,inf"], "argument --times: 'nan,inf'"),
    "times-empty": (["--times", ""], "argument --times: ''"),
    "times-empty-item": (["--times", "0.196,,0.198"], "argument --times: '0.196,,0.198'"),
    "times-outside": (["--times", "99"], "--times 99: no frame near t = 99 s (the frames span"),
    "width-0": (["--width", "0"], "argument --width: '0': expected a finite length > 0 in m"),
    "width-negative": (["--width", "-1"], "argument --width: '-1'"),
    "width-nan": (["--width", "nan"], "argument --width: 'nan'"),
    "width-inf": (["--width", "inf"], "argument --width: 'inf'"),
    "width-abc": (["--width", "abc"], "argument --width: 'abc'"),
    "width-1e-8": (["--width", "1e-8"], "TiB, more than 50% of the"),
    "spacing-0": (["--spacing", "0"], "argument --spacing: '0'"),
    "spacing-1e-9": (["--spacing", "1e-9"], "use a larger --width or --spacing"),
    "grid-abc": (["--grid", "abc"], "argument --grid: invalid choice: 'abc'"),
    "kernel-abc": (["--kernel", "box"], "argument --kernel: invalid choice: 'box'"),
    "output-dir-missing": (["-o", "/nonexistent-dir/f.h5"], "-o /nonexistent-dir/f.h5: /nonexistent-dir is not"),
}


@pytest.mark.parametrize("case", sorted(OPTION_CASES))
def test_fields_refuses_bad_option(case, fields_run, capsys):
    options, fragment = OPTION_CASES[case]
    refuse_fields(fields_run, fragment, capsys, *options)


def test_fields_refuses_output_over_its_input(fields_run, capsys):
    refuse_fields(fields_run, "trajectory.h5 exists and is not a fields file silowf wrote", capsys,
                  "-o", fields_run / "trajectory.h5")


def test_fields_memory_estimate_uses_the_available_memory(fields_run, capsys, monkeypatch):
    import cg.run_fields as rf

    monkeypatch.setattr(rf, "available_memory_bytes", lambda: 2.0**20)  # 1 MiB left
    msg = refuse_fields(fields_run, "more than 50% of the 0.000977 GiB of memory available", capsys)
    assert "use a larger --width or --spacing" in msg


# ---------------------------------------------------------------- report: discharge.csv and friends
def _table_edit(fn):
    def edit(p: Path):
        df = pd.read_csv(p)
        fn(df).to_csv(p, index=False)
    return edit


def _set_cell(col, row, value):
    def fn(df):
        df[col] = df[col].astype(object)
        df.loc[row, col] = value
        return df
    return fn


CSV_CASES = {
    "empty": (lambda p: p.write_bytes(b""), "empty file (expected a CSV table whose columns start time_s,"),
    "random-bytes": (lambda p: p.write_bytes(np.random.default_rng(2).bytes(3000)), "discharge.csv"),
    "wrong-columns": (lambda p: p.write_text("a,b,c\n1,2,3\n"), "no column(s) time_s, mass_in_silo_kg"),
    "missing-column": (_table_edit(lambda df: df.drop(columns=["basal_force_N"])), "no column(s) basal_force_N"),
    "renamed-column": (_table_edit(lambda df: df.rename(columns={"time_s": "t"})), "no column(s) time_s"),
    "header-only": (_table_edit(lambda df: df.iloc[:0]), "no data rows"),
    "non-numeric-cell": (_table_edit(_set_cell("flow_rate_grains_per_s", 5, "fast")),
                         "line 7: flow_rate_grains_per_s = 'fast' is not a number"),
    "time-nan": (_table_edit(_set_cell("time_s", 3, np.nan)), "line 5: time_s = nan"),
    "time-backwards": (_table_edit(_set_cell("time_s", 4, 0.0)), "line 6: time_s = 0.0 (expected finite times"),
    "directory": (lambda p: (p.unlink(), p.mkdir()), "cannot read: Is a directory"),
}


@pytest.mark.parametrize("case", sorted(CSV_CASES))
def test_report_refuses_bad_discharge_csv(case, report_run, tmp_path, capsys):
    make, fragment = CSV_CASES[case]
    make(report_run / "discharge.csv")
    out = tmp_path / "out"
    msg = assert_refused(["report", report_run, "-o", out], fragment, capsys, watch=[report_run, out])
    assert str(report_run / "discharge.csv") in msg


RUN_JSON_CASES = {
    "scene-list": ("scene.resolved.json", "[1]", "expected a JSON object, found list"),
    "scene-not-json": ("scene.resolved.json", "{", "not a readable JSON file"),
    "scene-grains-string": ("scene.resolved.json", '{"grains": "rods"}', "'grains' must be an object"),
    "scene-d-star-string": ("scene.resolved.json", '{"grains": {"d_star_m": "2 mm"}}',
                            "d_star_m = \"2 mm\", expected a number"),
    "summary-not-json": ("summary.json", "status: finished", "not a readable JSON file"),
    "summary-rate-string": ("summary.json", '{"peak_flow_rate_grains_per_s": "high"}',
                            "peak_flow_rate_grains_per_s = \"high\", expected a number"),
}


@pytest.mark.parametrize("case", sorted(RUN_JSON_CASES))
def test_report_refuses_bad_run_json(case, report_run, tmp_path, capsys):
    name, text, fragment = RUN_JSON_CASES[case]
    (report_run / name).write_text(text)
    out = tmp_path / "out"
    msg = assert_refused(["report", report_run, "-o", out], fragment, capsys, watch=[report_run, out])
    assert str(report_run / name) in msg


def test_report_refuses_missing_run_inputs(report_run, tmp_path, capsys):
    out = tmp_path / "out"
    assert_refused(["report", tmp_path / "nowhere", "-o", out], "is not a run directory", capsys, watch=[out])
    (report_run / "discharge.csv").unlink()
    assert_refused(["report", report_run, "-o", out], "has no discharge.csv", capsys, watch=[report_run, out])


def test_report_refuses_output_that_is_a_file(report_run, tmp_path, capsys):
    out = tmp_path / "out.png"
    out.write_text("x")
    assert_refused(["report", report_run, "-o", out], "exists and is not a directory", capsys,
                   watch=[report_run, out])


# ---------------------------------------------------------------- parse: damaged dumps
def _frames(path: Path) -> list[str]:
    """The frames of a dump as text blocks (each starting 'ITEM: TIMESTEP')."""
    text = path.read_text()
    parts = text.split("ITEM: TIMESTEP\n")
    assert parts[0] == ""
    return ["ITEM: TIMESTEP\n" + p for p in parts[1:]]


def _nth_line_after(block: str, item: str, k: int = 1) -> int:
    lines = block.splitlines(keepends=True)
    return next(i for i, ln in enumerate(lines) if ln.startswith(item)) + k


def _set_line(block: str, item: str, value: str, k: int = 1) -> str:
    lines = block.splitlines(keepends=True)
    lines[_nth_line_after(block, item, k)] = value
    return "".join(lines)


def _grains(fn):
    """A damaged copy of the real grains.dump: ``fn(frames) -> frames``."""
    return lambda src, dst: dst.write_text("".join(fn(_frames(src))))


def _mol_column_bad(frames):  # mol = 0 is no body id (-1 is: a body being removed)
    f = frames[1].splitlines(keepends=True)
    row = _nth_line_after(frames[1], "ITEM: ATOMS")
    parts = f[row].split(" ")
    parts[0] = "0"
    f[row] = " ".join(parts)
    return [frames[0], "".join(f)]


DUMP_CASES = {
    "timestep-repeated": (_grains(lambda fr: fr + [fr[-1]]), "frame 2 (timestep 16260), line "),
    "timestep-backwards": (_grains(lambda fr: fr + [fr[0]]), "frame 2 (timestep 15874), line "),
    "number-of-atoms-lying": (_grains(lambda fr: [_set_line(fr[0], "ITEM: NUMBER OF ATOMS", "299\n")] + fr[1:]),
                              "frame 0 (timestep 15874), line 10: NUMBER OF ATOMS is 299 but the frame has 300 rows"),
    "number-of-atoms-lying-more": (_grains(lambda fr: [_set_line(fr[0], "ITEM: NUMBER OF ATOMS", "301\n")]
                                           + fr[1:]),
                                   "NUMBER OF ATOMS is 301 but the frame has 300 rows"),
    "truncated-frame-mid-file": (_grains(lambda fr: [fr[0][: len(fr[0]) - 40] + "\n"] + fr[1:]),
                                 "frame 0 (timestep 15874), line 309: expected 13 values"),
    "non-numeric-value": (_grains(lambda fr: [fr[0].replace(" 0.0012 ", " 0.0O12 ", 1)] + fr[1:]),
                          "non-numeric value '0.0O12'"),
    "non-finite-position": (_grains(lambda fr: [fr[0]] + [_set_line(fr[1], "ITEM: ATOMS", "1 1 nan 0 0 0 0 0 0 "
                                                                    "0 0 0.0012 8.1e-06 \n")]),
                            "non-finite position x = nan"),
    "mol-zero": (_grains(_mol_column_bad), "id out of range"),
    "random-bytes": (lambda src, dst: dst.write_bytes(np.random.default_rng(3).bytes(2048)),
                     "not a LAMMPS/LIGGGHTS text dump"),
    "empty": (lambda src, dst: dst.write_bytes(b""), "empty file, not a LAMMPS/LIGGGHTS dump"),
    "blank-lines": (lambda src, dst: dst.write_text("\n \n\n"), "file holds only blank lines"),
    "timestep-garbage": (_grains(lambda fr: [fr[0], _set_line(fr[1], "ITEM: TIMESTEP", "soon\n")]),
                         "frame 1, line 311: bad value 'soon' for 'ITEM: TIMESTEP'"),
    "header-only": (lambda src, dst: dst.write_text("ITEM: TIMESTEP\n0\n"), "no complete frame header"),
}


@pytest.mark.parametrize("case", sorted(DUMP_CASES))
def test_parse_refuses_damaged_dump(case, tmp_path, capsys):
    make, fragment = DUMP_CASES[case]
    dump = tmp_path / "dumps" / "grains.dump"
    dump.parent.mkdir()
    make(SPHERES / "dumps" / "grains.dump", dump)
    out = tmp_path / "t.h5"
    msg = assert_refused(["parse", dump, "-o", out], fragment, capsys, watch=[dump.parent, out])
    assert str(dump) in msg


def test_parse_refuses_repeated_frames_of_a_run(tmp_path, capsys):
    # a restarted run appended to every dump of the same run directory: frames 0 1 | 1 (again)
    run = tmp_path / "run"
    shutil.copytree(SPHERES, run)
    for p in (run / "dumps").glob("*.dump"):
        fr = _frames(p)
        p.write_text("".join(fr + fr[1:]))
    msg = assert_refused(["parse", run], "timestep repeats 16260 (timesteps must increase", capsys, watch=[run])
    assert str(run / "dumps" / "grains.dump") in msg


RUN_DIR_CASES = {
    "columns-not-json": (lambda r: (r / "dumps" / "columns.json").write_text("{"), "column list is not valid JSON"),
    "scene-not-json": (lambda r: (r / "scene.resolved.json").write_text("{"), "resolved scene is not valid JSON"),
    "no-dumps": (lambda r: shutil.rmtree(r / "dumps"), "no dumps/ directory"),
    "no-dump-files": (lambda r: [p.unlink() for p in (r / "dumps").glob("*.dump")], "no *.dump files"),
}


@pytest.mark.parametrize("case", sorted(RUN_DIR_CASES))
def test_parse_refuses_bad_run_dir(case, tmp_path, capsys):
    make, fragment = RUN_DIR_CASES[case]
    run = tmp_path / "run"
    shutil.copytree(SPHERES, run)
    make(run)
    assert_refused(["parse", run], fragment, capsys, watch=[run])


def test_parse_refuses_bad_paths(tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(SPHERES, run)
    dump = run / "dumps" / "grains.dump"
    out = tmp_path / "t.h5"
    watch = [run, out]
    assert_refused(["parse", dump], "-o FILE.h5 is required", capsys, watch=watch)
    assert_refused(["parse", run, "-o", out], "-o: not used with a run directory", capsys, watch=watch)
    assert_refused(["parse", dump, run / "dumps", "-o", out], "dumps: a directory (give a run directory alone)",
                   capsys, watch=watch)
    assert_refused(["parse", tmp_path / "none.dump", "-o", out], "none.dump: no such file", capsys, watch=watch)
    loop = tmp_path / "loop.dump"
    os.symlink(loop.name, loop)
    assert_refused(["parse", loop, "-o", out], "loop.dump: no such file", capsys, watch=watch)
