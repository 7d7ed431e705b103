"""Engine faults (error, hang, wall-time limit, early exit, signal) and bad input: marked, never complete.

Fault injection replaces the engine binary (``$SILOWF_LIGGGHTS``) by small scripts that misbehave in one
way each; the signal test uses the real LIGGGHTS.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from procs import engine_pids

from silowf.errors import EngineError, RunInterrupted
from silowf.rundir import is_finished, read_summary
from silowf.runner import run_scene
from silowf.scene import scene_from_dict

SCENE = {"name": "fault", "grains": {"count": 20}, "silo": {"diameter": "8 d*", "orifice_diameter": "4 d*"},
         "measure": ["discharge"]}
ROOT = Path(__file__).resolve().parent.parent
SILOWF = [sys.executable, "-m", "silowf.cli"]


def fake_engine(tmp_path: Path, body: str) -> str:
    path = tmp_path / "fake-liggghts"
    path.write_text(f"""#!{sys.executable}
import sys, time
if "-h" in sys.argv:
    print("LIGGGHTS (Version FAKE 0.0, compiled never)")
    sys.exit(0)
{body}
""")
    path.chmod(0o755)
    return str(path)


@pytest.fixture
def use_engine(monkeypatch, tmp_path):
    def setter(body: str):
        from silowf.engines.liggghts import runtime as liggghts
        liggghts._info_for.cache_clear()
        monkeypatch.setenv("SILOWF_LIGGGHTS", fake_engine(tmp_path, body))
    return setter


def assert_marked(run_dir: Path, status: str, fragment: str):
    s = read_summary(run_dir)
    assert s["status"] == status
    assert fragment in s["error"]
    assert not is_finished(run_dir)
    assert not (run_dir / "discharge.csv").exists()


@pytest.mark.fault
def test_engine_error_line_is_quoted(tmp_path, use_engine):
    use_engine('print("SILOWF_PHASE fill", flush=True)\n'
               'print("ERROR: Illegal fix wall/gran command (../fix_wall_gran.cpp:123)", flush=True)\n'
               'sys.exit(1)')
    with pytest.raises(EngineError) as e:
        run_scene(scene_from_dict(SCENE), tmp_path / "run", show_progress=False)
    assert "ERROR: Illegal fix wall/gran command (../fix_wall_gran.cpp:123)" in str(e.value)
    assert e.value.engine_line.startswith("ERROR: Illegal fix wall/gran")
    assert_marked(tmp_path / "run", "failed", "Illegal fix wall/gran")
    assert "Illegal fix" in (tmp_path / "run" / "engine.log").read_text()


@pytest.mark.fault
def test_hang_is_detected_and_killed(tmp_path, use_engine):
    use_engine('print("SILOWF_PHASE fill", flush=True)\ntime.sleep(120)')
    t0 = time.monotonic()
    with pytest.raises(RunInterrupted, match="hang"):
        run_scene(scene_from_dict(SCENE), tmp_path / "run", show_progress=False, hang_timeout_s=1.0)
    assert time.monotonic() - t0 < 30
    assert_marked(tmp_path / "run", "interrupted", "no engine output for 1.0 s")


@pytest.mark.fault
def test_wall_time_limit(tmp_path, use_engine):
    use_engine('while True:\n    print("   100 0.001 20 1e-3 0.0", flush=True)\n    time.sleep(0.05)')
    with pytest.raises(RunInterrupted, match="wall-time limit"):
        run_scene(scene_from_dict(SCENE), tmp_path / "run", show_progress=False, wall_time_limit_s=1.0)
    assert_marked(tmp_path / "run", "interrupted", "wall-time limit of 1.0 s")


@pytest.mark.fault
def test_early_clean_exit_is_a_failure(tmp_path, use_engine):
    use_engine('print("SILOWF_PHASE fill", flush=True)\nsys.exit(0)')
    with pytest.raises(EngineError, match="stopped before the discharge finished"):
        run_scene(scene_from_dict(SCENE), tmp_path / "run", show_progress=False)
    assert_marked(tmp_path / "run", "failed", "stopped before")


@pytest.mark.fault
def test_crash_without_error_line(tmp_path, use_engine):
    use_engine('import os\nprint("SILOWF_PHASE fill", flush=True)\nos.kill(os.getpid(), 9)')
    with pytest.raises(EngineError, match="exited with status -9"):
        run_scene(scene_from_dict(SCENE), tmp_path / "run", show_progress=False)
    assert_marked(tmp_path / "run", "failed", "status -9")


def cli(*args, env=None, **kw):
    e = dict(os.environ, **(env or {}))
    return subprocess.run([*SILOWF, *args], capture_output=True, text=True, cwd=ROOT, env=e, **kw)


@pytest.mark.bad_input
def test_cli_bad_scene_exit_2_and_nothing_written(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("grains: {count: 10}\nsilo: {orifice_diameter: 1.0}\n")
    out = tmp_path / "run"
    p = cli("run", str(bad), "-o", str(out))
    assert p.returncode == 2
    assert "silo.orifice_diameter" in p.stderr and "Traceback" not in p.stderr
    assert not out.exists()


@pytest.mark.bad_input
def test_cli_missing_engine_exit_2(tmp_path):
    good = tmp_path / "s.yaml"
    good.write_text(json.dumps(SCENE))
    out = tmp_path / "run"
    p = cli("run", str(good), "-o", str(out), env={"SILOWF_LIGGGHTS": str(tmp_path / "nope")})
    assert p.returncode == 2 and "LIGGGHTS not found" in p.stderr
    assert not out.exists()


@pytest.mark.bad_input
def test_cli_superquadric_refused_with_reason(tmp_path):
    sq = tmp_path / "sq.yaml"
    sq.write_text(json.dumps({**SCENE, "grains": {"count": 10, "shape": "rod", "aspect_ratio": 3,
                                                   "representation": "superquadric"}}))
    no_build = {"SILOWF_CACHE_DIR": str(tmp_path / "empty-cache"), "SILOWF_LIGGGHTS_SUPERQUADRIC": ""}
    p = cli("run", str(sq), "-o", str(tmp_path / "run"), env=no_build)
    assert p.returncode == 2 and "atom_style superquadric" in p.stderr
    assert "silowf engines build-liggghts --superquadric" in p.stderr
    assert not (tmp_path / "run").exists()


@pytest.mark.bad_input
def test_existing_run_is_not_overwritten(tmp_path):
    good = tmp_path / "s.yaml"
    good.write_text(json.dumps(SCENE))
    out = tmp_path / "run"
    out.mkdir()
    (out / "precious.txt").write_text("keep me")
    p = cli("run", str(good), "-o", str(out))
    assert p.returncode == 2 and "--overwrite" in p.stderr
    assert (out / "precious.txt").read_text() == "keep me"
    p = cli("run", str(good), "-o", str(out), "--overwrite")
    assert p.returncode == 2 and "not a silowf run" in p.stderr  # still refuses: not a run directory
    assert (out / "precious.txt").exists()


@pytest.mark.engine
@pytest.mark.fault
def test_sigterm_marks_interrupted_and_kills_engine(tmp_path, scene_path):
    out = tmp_path / "run"
    proc = subprocess.Popen([*SILOWF, "run", str(scene_path("ci-spheres")), "-o", str(out), "-q"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        log = out / "engine.log"
        if log.exists() and "SILOWF_PHASE settle" in log.read_text(errors="replace"):
            break
        time.sleep(0.1)
    else:
        proc.kill()
        pytest.fail("the engine never reached the settle phase")
    assert engine_pids(out), "the engine should be running"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 4, err
    s = read_summary(out)
    assert s["status"] == "interrupted" and "signal" in s["error"]
    time.sleep(0.5)
    assert engine_pids(out) == []
    assert not is_finished(out)


@pytest.mark.fault
def test_full_disk_during_atomic_write_keeps_the_old_file(tmp_path, monkeypatch):
    from silowf import atomic
    target = tmp_path / "summary.json"
    atomic.write_json(target, {"status": "finished", "n": 1})
    real_write = Path.write_text

    def full(self, *a, **k):
        if self.name.startswith(".summary.json."):
            real_write(self, "{\"status\": \"fini")  # a partial write, then the disk is full
            raise OSError(28, "No space left on device", str(self))
        return real_write(self, *a, **k)

    monkeypatch.setattr(Path, "write_text", full)
    with pytest.raises(OSError, match="No space left"):
        atomic.write_json(target, {"status": "running"})
    assert json.loads(target.read_text()) == {"status": "finished", "n": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]  # no temporary file left behind


@pytest.mark.engine
@pytest.mark.fault
def test_full_disk_after_the_engine_marks_the_run_failed(tmp_path, monkeypatch, capsys):
    from silowf import discharge
    from silowf.cli import main
    earlier = tmp_path / "earlier"
    earlier.mkdir()
    (earlier / "summary.json").write_text('{"status": "finished"}')

    def full(result, path):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(discharge, "write_discharge_csv", full)
    scene = tmp_path / "s.yaml"
    scene.write_text(json.dumps({**SCENE, "grains": {"count": 30}}))
    status = main(["run", str(scene), "-o", str(tmp_path / "run"), "-q"])
    err = capsys.readouterr().err
    assert status == 1 and "No space left on device" in err and "Traceback" not in err
    s = read_summary(tmp_path / "run")
    assert s["status"] == "failed" and "No space left" in s["error"]
    assert not is_finished(tmp_path / "run")
    assert (earlier / "summary.json").read_text() == '{"status": "finished"}'


def test_no_shell_no_pickle_no_eval_in_the_code():
    import re
    bad = re.compile(r"shell\s*=\s*True|os\.system\(|os\.popen\(|\bpickle\b|\beval\(|\bexec\(|yaml\.load\(|"
                     r"yaml\.unsafe_load|allow_pickle\s*=\s*True")
    hits = []
    for path in list((ROOT / "silowf").rglob("*.py")) + list((ROOT / "cg").rglob("*.py")):
        for k, line in enumerate(path.read_text().splitlines(), 1):
            if bad.search(line) and not line.lstrip().startswith("#"):
                hits.append(f"{path.relative_to(ROOT)}:{k}: {line.strip()}")
    assert hits == []
