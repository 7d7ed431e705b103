"""``silowf run`` / ``render`` flags (issue #19, defect 10): every odd value is refused before anything runs.

``--hang-timeout nan`` used to switch the hang watchdog off and ``0``/``-1`` stopped the run at once with
exit 4; ``--np abc`` gave argparse's two-line usage error. Each case: exit 2, one line naming the option
and the allowed range, nothing written (the output folder stays absent).
"""

from __future__ import annotations

import json
import math

import pytest
from refusal import assert_refused

from silowf.errors import InputError
from silowf.runner import ranks_option, run_scene, seconds_option
from silowf.scene import scene_from_dict

SCENE = {"name": "flags", "grains": {"count": 20}, "silo": {"diameter": "8 d*", "orifice_diameter": "4 d*"},
         "measure": ["discharge"]}
EXACT_RODS = {**SCENE, "engine": "reference",
              "grains": {"count": 20, "shape": "rod", "aspect_ratio": 3, "representation": "exact"}}
SECONDS = "must be a finite number of seconds > 0"


@pytest.fixture
def scene(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(json.dumps(SCENE))
    return path


@pytest.mark.bad_input
@pytest.mark.parametrize("value", ["0", "-1", "1e9", "abc", "1000000000", "257", "1.5", "", "2 ranks", "0x2"])
def test_np(value, scene, tmp_path, capsys):
    msg = assert_refused(["run", scene, "-o", tmp_path / "run", "--np", value],
                         "--np: must be a whole number of ranks from 1 to 256", capsys, watch=[tmp_path / "run"])
    assert repr(value) in msg


@pytest.mark.bad_input
@pytest.mark.parametrize("value", ["0", "-7", "abc", "257"])
def test_render_np(value, scene, tmp_path, capsys):
    assert_refused(["render", scene, "-o", tmp_path / "deck", "--np", value], "--np: must be a whole number",
                   capsys, watch=[tmp_path / "deck"])


@pytest.mark.bad_input
@pytest.mark.parametrize("option", ["--wall-time", "--hang-timeout"])
@pytest.mark.parametrize("value", ["nan", "0", "-1", "-5", "inf", "-inf", "1e400", "abc", ""])
def test_time_limits(option, value, scene, tmp_path, capsys):
    msg = assert_refused(["run", scene, "-o", tmp_path / "run", f"{option}={value}"], f"{option}: {SECONDS}",
                         capsys, watch=[tmp_path / "run"])
    assert repr(value) in msg


@pytest.mark.bad_input
@pytest.mark.parametrize("value", ["foo", "LIGGGHTS", ""])
def test_engine_name(value, scene, tmp_path, capsys):
    assert_refused(["run", scene, "-o", tmp_path / "run", "--engine", value], "--engine: ", capsys,
                   watch=[tmp_path / "run"])


@pytest.mark.bad_input
def test_engine_override_that_the_scene_forbids(tmp_path, capsys):
    exact = tmp_path / "exact.yaml"
    exact.write_text(json.dumps(EXACT_RODS))
    assert_refused(["run", exact, "-o", tmp_path / "run", "--engine", "liggghts"],
                   "--engine: grains.representation: 'exact' spherocylinders run only with engine 'reference'",
                   capsys, watch=[tmp_path / "run"])


@pytest.mark.bad_input
@pytest.mark.parametrize("name, value", [("wall_time_limit_s", math.nan), ("hang_timeout_s", 0.0),
                                         ("hang_timeout_s", -1.0), ("wall_time_limit_s", math.inf)])
def test_library_callers_are_refused_too(name, value, tmp_path):
    """Campaign workers call run_scene directly: the same limits apply there, before anything is written."""
    with pytest.raises(InputError, match=f"{name}: {SECONDS}"):
        run_scene(scene_from_dict(SCENE), tmp_path / "run", show_progress=False, **{name: value})
    assert not (tmp_path / "run").exists()


def test_good_values_pass():
    assert ranks_option("4") == 4 and ranks_option(" 2 ") == 2 and ranks_option(256) == 256
    assert seconds_option("--wall-time", "1.5") == 1.5 and seconds_option("--wall-time", None) is None
    assert seconds_option("--hang-timeout", "600") == 600.0
