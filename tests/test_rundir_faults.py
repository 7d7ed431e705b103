"""Faults around a run directory (issue #19): probes, ``kill -9``, a full disk, a broken engine build.

End to end on the real LIGGGHTS (small scenes, a few seconds each). The full-disk test mounts a tiny tmpfs
in a private mount namespace (``unshare -m``, root only), so nothing outside the test sees it.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from procs import engine_pids
from refusal import assert_refused, snapshot
from rundirhelp import TINY

from silowf.cli import main
from silowf.engines import doctor
from silowf.engines.liggghts import runtime as liggghts
from silowf.rundir import MARKER, RunStatus, check_claim, effective_status, foreign_entries, read_summary

ROOT = Path(__file__).resolve().parent.parent
SILOWF = [sys.executable, "-m", "silowf.cli"]
#: Long enough to be killed while it runs (about 30 s if left alone).
LONG = {**TINY, "grains": {**TINY["grains"], "count": 300}, "time": {**TINY["time"], "max_settle_time": 2.0}}


def write_scene(path: Path, data: dict) -> Path:
    path.write_text(json.dumps(data))
    return path


def old_run_folder(path: Path) -> Path:
    """A folder holding an earlier run's LIGGGHTS log (which a probe started there used to overwrite)."""
    path.mkdir()
    (path / "log.liggghts").write_text("LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0)\n# the earlier run's log\n")
    (path / "notes.txt").write_text("mine\n")
    return path


def cli(*args, cwd=ROOT, **kw):
    return subprocess.run([*SILOWF, *map(str, args)], capture_output=True, text=True, cwd=cwd, **kw)


@pytest.fixture
def fresh_probes():
    """Forget cached probe results, so that every probe really runs in the test."""
    from silowf.engines.lammps import runtime as lammps
    liggghts._info_for.cache_clear()
    lammps._info_in_child.cache_clear()
    yield
    liggghts._info_for.cache_clear()
    lammps._info_in_child.cache_clear()


# ---------------------------------------------------------------------------------------------- defect 2
@pytest.mark.engine
def test_doctor_probes_write_nothing_in_the_callers_folder(tmp_path, monkeypatch, capsys, fresh_probes):
    here = old_run_folder(tmp_path / "old-run")
    monkeypatch.setenv(liggghts.SUPERQUADRIC_ENV, liggghts.find_binary())  # probe a "superquadric" build too
    monkeypatch.chdir(here)
    before = snapshot([here])
    assert main(["doctor"]) == 0
    out = capsys.readouterr().out
    assert "liggghts   ok" in out and "lammps" in out
    assert snapshot([here]) == before


@pytest.mark.engine
@pytest.mark.bad_input
def test_refused_run_leaves_the_callers_log_alone(tmp_path, monkeypatch, capsys, fresh_probes):
    """The engine probe of a refused run (no superquadric build) is started from inside an old run folder."""
    here = old_run_folder(tmp_path / "old-run")
    sq = write_scene(tmp_path / "sq.yaml", {**TINY, "grains": {"count": 10, "shape": "rod", "aspect_ratio": 3,
                                                               "representation": "superquadric"}})
    monkeypatch.setenv("SILOWF_CACHE_DIR", str(tmp_path / "empty-cache"))
    monkeypatch.delenv(liggghts.SUPERQUADRIC_ENV, raising=False)
    monkeypatch.chdir(here)
    assert_refused(["run", sq, "-o", tmp_path / "run"], "atom_style superquadric", capsys,
                   watch=[here, tmp_path / "run"])


@pytest.fixture(scope="module")
def real_run(tmp_path_factory):
    """A real LIGGGHTS run started from inside an old run folder: (old folder, its snapshot before, run)."""
    tmp = tmp_path_factory.mktemp("real-run")
    here = old_run_folder(tmp / "old-run")
    before = snapshot([here])
    out = tmp / "run"
    p = cli("run", write_scene(tmp / "tiny.yaml", TINY), "-o", out, "-q", cwd=here, timeout=60)
    assert p.returncode == 0, p.stderr
    return here, before, out


@pytest.mark.engine
def test_run_from_an_old_run_folder_keeps_its_log(real_run):
    here, before, out = real_run
    assert snapshot([here]) == before
    assert foreign_entries(out) == []  # everything a real run writes belongs to the layout
    marker = json.loads((out / MARKER).read_text())
    assert marker["kind"] == "run" and marker["scene_hash"] == read_summary(out)["scene_hash"]


@pytest.mark.engine
def test_overwrite_replaces_a_real_run(real_run, tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(real_run[2], copy, symlinks=True)
    first = json.loads((copy / MARKER).read_text())
    (copy / "plots").mkdir()
    (copy / "plots" / "tiny_vs_mass.png").write_bytes(b"png")  # as silowf report leaves it
    p = cli("run", write_scene(tmp_path / "tiny.yaml", TINY), "-o", copy, "-q", "--overwrite", timeout=60)
    assert p.returncode == 0, p.stderr
    assert json.loads((copy / MARKER).read_text())["created_unix"] > first["created_unix"]
    assert read_summary(copy)["status"] == "finished" and not (copy / "plots").exists()


@pytest.mark.engine
def test_reference_run_fits_the_layout(tmp_path):
    rods = {**TINY, "engine": "reference", "grains": {**TINY["grains"], "shape": "rod", "aspect_ratio": 2,
                                                      "representation": "exact"}}
    p = cli("run", write_scene(tmp_path / "ref.yaml", rods), "-o", tmp_path / "run", "-q", timeout=60)
    assert p.returncode == 0, p.stderr
    assert foreign_entries(tmp_path / "run") == []


# ---------------------------------------------------------------------------------------------- defect 7
@pytest.mark.parametrize("engine, rep, expected", [("reference", "exact", {"scene.resolved.json", "dumps/"}),
                                                   ("lammps", "multisphere", {"in.silo", "lammps_plan.json"})])
def test_render_goes_through_the_scenes_engine(engine, rep, expected, tmp_path, capsys):
    data = {**TINY, "engine": engine, "grains": {**TINY["grains"], "shape": "rod", "aspect_ratio": 2,
                                                 "representation": rep, "spheres_per_rod": 2}}
    if engine == "reference":
        del data["grains"]["spheres_per_rod"]
    out = tmp_path / "deck"
    assert main(["render", str(write_scene(tmp_path / "s.yaml", data)), "-o", str(out)]) == 0
    printed = capsys.readouterr()
    assert "Traceback" not in printed.err and f"{engine} input in {out}" in printed.out
    assert expected <= {p.name + "/" * p.is_dir() for p in out.iterdir()}
    assert json.loads((out / MARKER).read_text())["kind"] == "deck"
    assert foreign_entries(out) == []


# --------------------------------------------------------------------------------------------- defect 15
def test_doctor_labels_a_failing_superquadric_build_broken(tmp_path, monkeypatch, capsys, fresh_probes):
    broken = tmp_path / "liggghts-sq"
    broken.write_text("#!/bin/sh\necho 'liggghts: error while loading shared libraries: libmpi.so.40' >&2\n"
                      "exit 127\n")
    broken.chmod(0o755)
    monkeypatch.setenv(liggghts.SUPERQUADRIC_ENV, str(broken))
    entry = doctor.report()["liggghts_superquadric"]
    assert entry["state"] == "broken" and "libmpi.so.40" in entry["error"] and "exit status 127" in entry["error"]
    doctor.print_report(doctor.report())
    line = next(ln for ln in capsys.readouterr().out.splitlines() if "+superq." in ln)
    assert "BROKEN" in line and "libmpi.so.40" in line and " ok " not in line


# --------------------------------------------------------------------------------------------- defect 11
QUIET_ENGINE = f"""#!{sys.executable}
import sys, time
if "-h" in sys.argv:
    print("LIGGGHTS (Version FAKE 0.0, compiled never)")
    sys.exit(0)
print("SILOWF_PHASE settle", flush=True)
time.sleep(60)  # a long phase without output: nothing (no SIGPIPE) tells it that its reader is gone
"""


@pytest.mark.engine
@pytest.mark.fault
@pytest.mark.parametrize("engine", ["liggghts", "quiet-fake"])
def test_kill_9_takes_the_engine_down_and_the_run_reads_interrupted(engine, tmp_path):
    env = dict(os.environ)
    if engine == "quiet-fake":
        fake = tmp_path / "fake-liggghts"
        fake.write_text(QUIET_ENGINE)
        fake.chmod(0o755)
        env[liggghts.BINARY_ENV] = str(fake)
    out = tmp_path / "run"
    proc = subprocess.Popen([*SILOWF, "run", str(write_scene(tmp_path / "long.yaml", LONG)), "-o", str(out), "-q"],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    deadline = time.monotonic() + 60
    while "SILOWF_PHASE settle" not in ((out / "engine.log").read_text(errors="replace")
                                        if (out / "engine.log").exists() else ""):
        assert time.monotonic() < deadline, "the engine never reached the settle phase"
        time.sleep(0.1)
    assert engine_pids(out), "the engine should be running"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    deadline = time.monotonic() + 10
    while engine_pids(out) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert engine_pids(out) == [], "the engine outlived the silowf that started it"
    s = read_summary(out)
    assert s["status"] == "running" and effective_status(s) is RunStatus.INTERRUPTED
    check_claim(out, overwrite=True)  # a later `silowf run --overwrite` may replace it


# --------------------------------------------------------------------------------------------- defect 14
_MOUNT = r"""
import json, os, subprocess, sys, time
mnt, size = sys.argv[1:3]
subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", mnt], check=True)
"""
_RUN_ON_FULL_DISK = _MOUNT + r"""
run = os.path.join(mnt, "run")
t0 = time.monotonic()
p = subprocess.run([sys.executable, "-m", "silowf.cli", "run", sys.argv[3], "-o", run, "-q"], capture_output=True,
                   text=True, timeout=120)
elapsed = time.monotonic() - t0
def cwd(pid):
    try:
        return os.readlink(f"/proc/{pid}/cwd")
    except OSError:
        return None
alive = [d for d in os.listdir("/proc") if d.isdigit() and cwd(d) == run]
try:
    with open(os.path.join(run, "summary.json")) as f:
        summary = json.load(f)
except FileNotFoundError:
    summary = None
print(json.dumps({"rc": p.returncode, "stderr": p.stderr, "elapsed": elapsed, "alive": alive,
                  "summary": summary, "files": sorted(os.listdir(run))}))
"""
_REWRITE_ON_FULL_DISK = _MOUNT + r"""
from silowf import atomic
path = os.path.join(mnt, "summary.json")
atomic.write_json(path, {"status": "running"}, reserve_bytes=8192)
fd = os.open(os.path.join(mnt, "filler"), os.O_WRONLY | os.O_CREAT)
try:  # the disk fills up
    while True:
        os.write(fd, b"x" * 4096)
except OSError:
    os.close(fd)
out = {}
for key, data in (("fits", {"status": "failed", "error": "No space left on device " * 50}),
                  ("too_long", {"status": "failed", "error": "x" * 9000})):
    try:
        atomic.rewrite_json(path, data)
        out[key] = "written"
    except OSError as e:
        out[key] = f"{e.filename}: {e.strerror}"
    with open(path) as f:
        out[key + "_on_disk"] = json.load(f)
out["left"] = sorted(os.listdir(mnt))
print(json.dumps(out))
"""


def on_tiny_disk(tmp_path: Path, size: str, code: str, *args: str) -> dict:
    """Run ``code`` in a private mount namespace with a ``size`` tmpfs at argv[1]; its last line, parsed."""
    if os.geteuid() != 0 or not shutil.which("unshare") or subprocess.run(
            ["unshare", "-m", "true"], capture_output=True).returncode != 0:
        pytest.skip("needs root and unshare -m to mount a tiny tmpfs privately")
    mnt = tmp_path / "disk"
    mnt.mkdir()
    p = subprocess.run(["unshare", "-m", sys.executable, "-c", code, str(mnt), size, *args], capture_output=True,
                       text=True, cwd=ROOT, timeout=180)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.splitlines()[-1])


def one_error_line(stderr: str) -> str:
    err = [ln for ln in stderr.splitlines() if ln.startswith("silowf: error:")]
    assert len(err) == 1 and "Traceback" not in stderr, stderr
    return err[0]


@pytest.mark.engine
@pytest.mark.fault
def test_full_disk_names_the_file_marks_the_run_failed_and_stops_the_engine(tmp_path):
    r = on_tiny_disk(tmp_path, "120k", _RUN_ON_FULL_DISK, str(write_scene(tmp_path / "tiny.yaml", TINY)))
    err = one_error_line(r["stderr"])
    assert r["rc"] == 1 and f"{tmp_path / 'disk' / 'run'}/" in err and "No space left on device" in err
    assert r["summary"]["status"] == "failed" and "No space left on device" in r["summary"]["error"]
    assert r["alive"] == [] and r["elapsed"] < 20  # the engine was stopped at once, not after 30 s


@pytest.mark.engine
@pytest.mark.fault
def test_disk_full_before_the_run_starts_names_the_summary(tmp_path):
    r = on_tiny_disk(tmp_path, "8k", _RUN_ON_FULL_DISK, str(write_scene(tmp_path / "tiny.yaml", TINY)))
    err = one_error_line(r["stderr"])
    assert r["rc"] == 1 and f"{tmp_path / 'disk' / 'run' / 'summary.json'}: No space left on device" in err
    assert r["summary"] is None and r["files"] == [MARKER] and r["alive"] == []


@pytest.mark.fault
def test_summary_is_rewritten_in_place_on_a_full_disk(tmp_path):
    r = on_tiny_disk(tmp_path, "64k", _REWRITE_ON_FULL_DISK)
    assert r["fits"] == "written" and r["fits_on_disk"]["status"] == "failed"
    assert r["too_long"].endswith("summary.json: No space left on device (and 9038 bytes do not fit in place)")
    assert r["too_long_on_disk"] == r["fits_on_disk"]  # left as it was
    assert r["left"] == ["filler", "summary.json"]  # no temporary file left behind
