"""``summary.json`` read as a typed :class:`silowf.rundir.RunSummary`: one name per quantity, a schema version,
a damaged file refused (exit 2) naming the file and the field; and the accuracy study's own files in a run
directory belong to the layout."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from silowf import __version__
from silowf.errors import InputError
from silowf.rundir import (SUMMARY, SUMMARY_SCHEMA_VERSION, RunStatus, RunSummary, accuracy_cg_name,
                           foreign_entries, load_summary)

FINISHED = {"status": "finished", "engine": "liggghts", "engine_version": "3.8.0", "scene_name": "s",
            "scene_hash": "0123456789abcdef", "ranks": 1, "host": "h", "started_unix": 1.7e9, "pid": 123,
            "wall_time_s": 12.5, "cpu_time_s": 11, "n_grains_inserted": 250, "open_time_s": 0.8,
            "end_time_s": 3.1, "t_open_s": 0.8, "t_end_s": 2.6, "steady_interval_s": [1.0, 2.2],
            "packing_fraction_settled": 0.55, "initial_flow_rate_grains_per_s": 210.0,
            "peak_flow_rate_grains_per_s": 260.0, "end_reason": "empty"}


def _write(tmp_path, data) -> None:
    (tmp_path / SUMMARY).write_text(json.dumps(data) if not isinstance(data, str) else data)


def test_one_name_per_quantity(tmp_path):
    _write(tmp_path, {**FINISHED, "schema_version": SUMMARY_SCHEMA_VERSION})
    s = load_summary(tmp_path)
    assert s.status is RunStatus.FINISHED and s.schema_version == SUMMARY_SCHEMA_VERSION
    assert (s.open_time_s, s.simulation_end_s, s.discharge_end_s) == (0.8, 3.1, 2.6)
    assert s.cpu_time_s == 11.0 and isinstance(s.cpu_time_s, float) and s.n_grains_inserted == 250
    assert s.data["t_end_s"] == 2.6  # the file's keys are kept as written


def test_a_file_of_before_the_schema_version_and_the_analysis_synonym(tmp_path):
    old = {k: v for k, v in FINISHED.items() if k != "open_time_s"}
    _write(tmp_path, old)
    s = load_summary(tmp_path)
    assert s.schema_version == 1 and s.open_time_s == 0.8  # read from t_open_s


def test_the_discharge_end_never_falls_back_to_the_simulation_end(tmp_path):
    """``t_end_s`` (99.5 % discharged) and ``end_time_s`` (the engine stopped) are different quantities: a
    run whose analysis found no discharge end has none, whatever the simulation's end."""
    _write(tmp_path, {**FINISHED, "t_end_s": None, "steady_interval_s": [None, None]})
    s = load_summary(tmp_path)
    assert s.discharge_end_s is None and s.simulation_end_s == 3.1 and s.steady_interval_s is None


def test_steady_window(tmp_path):
    _write(tmp_path, FINISHED)
    assert load_summary(tmp_path).steady_window(0.0, 10.0) == (1.0, 2.2)  # the analysis' interval
    _write(tmp_path, {**FINISHED, "steady_interval_s": None})
    assert load_summary(tmp_path).steady_window(1.0, 3.0) == pytest.approx((1.4, 2.8))  # 20 % … 90 %
    _write(tmp_path, {**FINISHED, "steady_interval_s": [2.0, 2.0]})  # empty: the fallback
    assert load_summary(tmp_path).steady_window(0.0, 1.0) == pytest.approx((0.2, 0.9))


@pytest.mark.bad_input
@pytest.mark.parametrize("change, field", [
    ({"status": "done"}, "status"),
    ({"status": None}, "status"),
    ({"pid": "123"}, "pid"),
    ({"ranks": True}, "ranks"),
    ({"cpu_time_s": "fast"}, "cpu_time_s"),
    ({"t_end_s": [2.6]}, "t_end_s"),
    ({"steady_interval_s": [1.0]}, "steady_interval_s"),
    ({"schema_version": SUMMARY_SCHEMA_VERSION + 1}, "schema_version"),
    ({"engine": 3}, "engine"),
])
def test_a_damaged_summary_is_refused_naming_the_file_and_the_field(tmp_path, change, field):
    _write(tmp_path, {**FINISHED, **change})
    with pytest.raises(InputError) as e:
        load_summary(tmp_path)
    assert e.value.exit_status == 2
    assert str(tmp_path / SUMMARY) in str(e.value) and f"'{field}'" in str(e.value)


@pytest.mark.bad_input
@pytest.mark.parametrize("text, what", [("{not json", "not a readable JSON"), ("[1, 2]", "not a run summary"),
                                        (None, "no such file")])
def test_an_unreadable_summary_is_refused_naming_the_file(tmp_path, text, what):
    if text is not None:
        _write(tmp_path, text)
    with pytest.raises(InputError) as e:
        load_summary(tmp_path)
    assert e.value.exit_status == 2 and str(tmp_path / SUMMARY) in str(e.value) and what in str(e.value)


#: the keys of a run's first summary.json, in the order silowf wrote them before the runner carried a RunSummary
FIRST_KEYS = ["status", "engine", "engine_version", "silowf_version", "scene_name", "scene_hash", "ranks", "host",
              "started_unix", "pid", "schema_version"]


def _begun(tmp_path) -> RunSummary:
    return RunSummary.begin(tmp_path / SUMMARY, engine="liggghts", engine_version="3.8.0", scene_name="t",
                            scene_hash="0123456789abcdef", ranks=1, host="h", pid=123, started_unix=1.7e9)


def test_the_runner_writes_the_schema_version(tmp_path):
    _write(tmp_path, _begun(tmp_path).to_json())
    s = load_summary(tmp_path)
    assert s.schema_version == SUMMARY_SCHEMA_VERSION and s.status is RunStatus.RUNNING and s.ranks == 1
    assert list(s.data) == FIRST_KEYS and s.data["silowf_version"] == __version__


def test_an_updated_summary_keeps_its_keys_in_place_and_is_json_safe(tmp_path):
    first = _begun(tmp_path)
    s = first.updated(wall_time_s=12.5, n_grains_inserted=np.int64(250), open_time_s=np.float64(0.8),
                      steady_interval_s=(1.0, math.nan), packing_fraction_settled=math.inf,
                      clogged=np.bool_(False))
    s = s.updated(RunStatus.FINISHED, finished_unix=1.7e9 + 60)
    assert first.status is RunStatus.RUNNING and list(first.data) == FIRST_KEYS  # a copy: the first is kept
    assert s.status is RunStatus.FINISHED and list(s.data)[0] == "status"
    assert list(s.data) == FIRST_KEYS + ["wall_time_s", "n_grains_inserted", "open_time_s", "steady_interval_s",
                                         "packing_fraction_settled", "clogged", "finished_unix"]
    data = s.to_json()
    assert json.loads(json.dumps(data, allow_nan=False)) == data  # strict JSON: NaN/inf became null
    assert data["steady_interval_s"] == [1.0, None] and data["packing_fraction_settled"] is None
    assert type(data["n_grains_inserted"]) is int and type(data["clogged"]) is bool
    assert (s.n_grains_inserted, s.open_time_s, s.steady_interval_s) == (250, 0.8, None)
    failed = s.updated(RunStatus.FAILED, error="liggghts failed: ERROR: x")
    assert failed.status is RunStatus.FAILED and list(failed.data)[-1] == "error"


@pytest.mark.bad_input
def test_an_update_of_the_wrong_type_is_refused_naming_the_field(tmp_path):
    with pytest.raises(InputError) as e:
        _begun(tmp_path).updated(ranks="two")
    assert "'ranks'" in str(e.value)


def test_the_accuracy_study_files_are_in_the_layout(tmp_path):
    (tmp_path / ".silowf-run.json").write_text("{}")
    names = [accuracy_cg_name("gaussian", 0.25), accuracy_cg_name("lucy", 0.125, ".h5"),
             accuracy_cg_name("shifted_gaussian", 0.5, ".xdmf"), "accuracy_rusage.json", "accuracy_force.json",
             f".{accuracy_cg_name('lucy', 0.5)}.k2j3h4.tmp"]
    for n in names:
        (tmp_path / n).write_text("x")
    (tmp_path / "accuracy_cg_notes.txt").write_text("mine")
    assert foreign_entries(tmp_path) == ["accuracy_cg_notes.txt"]
