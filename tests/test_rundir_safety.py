"""Nothing a user owns is ever at risk (issue #19): output folders, ``--overwrite`` and the run marker.

Every refusal goes through :func:`refusal.assert_refused` (exit 2, one message line naming the folder or
file and what is allowed, no traceback, watched paths byte for byte unchanged). Read-only folders are
tried as the unprivileged user ``nobody`` (the tests run as root, who may write anywhere).
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from refusal import assert_refused, snapshot
from rundirhelp import TINY

from silowf import rundir
from silowf.rundir import MARKER, RunKind, RunStatus, claim, effective_status, foreign_entries

TESTS = Path(__file__).resolve().parent


@pytest.fixture
def scene(tmp_path) -> Path:
    path = tmp_path / "tiny.yaml"
    path.write_text(json.dumps(TINY))
    return path


def user_folder(path: Path, **files: str) -> Path:
    """A folder of the user's: the given files (name → content; '/' in a name makes sub-folders)."""
    path.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (path / name).parent.mkdir(parents=True, exist_ok=True)
        (path / name).write_text(text)
    return path


def silowf_run_dir(path: Path) -> Path:
    """A run directory as silowf leaves it (marker, summary, dumps, meshes), without running an engine."""
    claim(path, RunKind.RUN, "0123456789abcdef")
    (path / "summary.json").write_text(json.dumps({"status": "finished"}))
    user_folder(path, **{"dumps/grains.dump": "ITEM: TIMESTEP\n", "meshes/plate.stl": "solid plate\n",
                         "engine.log": "SILOWF_DONE\n", "plots/tiny_vs_mass.png": "png"})
    return path


# ---------------------------------------------------------------------------------------------- defect 1
@pytest.mark.bad_input
@pytest.mark.parametrize("verb", ["run", "render"])
def test_overwrite_never_removes_a_folder_without_marker(verb, scene, tmp_path, capsys):
    p = user_folder(tmp_path / "p", **{"summary.json": '{"x":1}', "thesis.tex": "mine"})
    assert_refused([verb, scene, "-o", p, "--overwrite"], f"-o {p}: not a silowf run directory", capsys,
                   watch=[p])


@pytest.mark.bad_input
def test_user_folder_with_resolved_json_is_not_a_run(scene, tmp_path, capsys):
    p = user_folder(tmp_path / "p", **{"scene.resolved.json": "{}", "notes.md": "mine"})
    assert_refused(["run", scene, "-o", p, "--overwrite"], "has no .silowf-run.json", capsys, watch=[p])


@pytest.mark.bad_input
def test_old_run_dir_without_marker_says_how_to_proceed(scene, tmp_path, capsys):
    old = silowf_run_dir(tmp_path / "old")
    (old / MARKER).unlink()  # as an earlier silowf left it
    msg = assert_refused(["run", scene, "-o", old, "--overwrite"], "remove it yourself or choose another -o",
                         capsys, watch=[old])
    assert "before run markers" in msg


@pytest.mark.bad_input
@pytest.mark.parametrize("verb", ["run", "render"])
def test_not_empty_without_overwrite(verb, scene, tmp_path, capsys):
    p = user_folder(tmp_path / "p", **{"in.silo": "my own deck"})
    assert_refused([verb, scene, "-o", p], "not empty; choose another or pass --overwrite", capsys, watch=[p])


@pytest.mark.bad_input
def test_render_overwrite_keeps_a_users_own_deck(scene, tmp_path, capsys):
    p = user_folder(tmp_path / "deck", **{"in.silo": "# my hand-tuned deck\n", "meshes/plate.stl": "mine"})
    assert_refused(["render", scene, "-o", p, "--overwrite"], "not a silowf run directory", capsys, watch=[p])


@pytest.mark.bad_input
@pytest.mark.parametrize("extra, named", [
    ({"thesis.tex": "mine"}, "thesis.tex"),
    ({"dumps/notes.txt": "mine"}, "dumps/notes.txt"),
    ({"meshes/my_silo.stl": "mine"}, "meshes/my_silo.stl"),
    ({"plots/figure.pdf": "mine"}, "plots/figure.pdf"),
    ({"mydata/run1.csv": "1,2"}, "mydata"),
    ({"dumps/sub/x.dump": "mine"}, "dumps/sub"),
], ids=["top-file", "in-dumps", "in-meshes", "plot-suffix", "own-folder", "folder-in-dumps"])
def test_marked_dir_with_foreign_files_is_refused(extra, named, scene, tmp_path, capsys):
    d = silowf_run_dir(tmp_path / "run")
    user_folder(d, **extra)
    msg = assert_refused(["run", scene, "-o", d, "--overwrite"], "holds files silowf did not write", capsys,
                         watch=[d])
    assert named in msg


@pytest.mark.bad_input
def test_many_foreign_files_are_counted(scene, tmp_path, capsys):
    d = silowf_run_dir(tmp_path / "run")
    user_folder(d, **{f"chapter{k}.tex": "mine" for k in range(8)})
    assert_refused(["run", scene, "-o", d, "--overwrite"], "and 3 more", capsys, watch=[d])


@pytest.mark.bad_input
def test_fifo_in_marked_dir_is_foreign(scene, tmp_path, capsys):
    d = silowf_run_dir(tmp_path / "run")
    os.mkfifo(d / "engine.pipe")
    # refusal.snapshot would open the FIFO and block: watch everything else, and the FIFO by hand
    assert_refused(["run", scene, "-o", d, "--overwrite"], "engine.pipe", capsys,
                   watch=[p for p in d.iterdir() if p.name != "engine.pipe"])
    assert (d / "engine.pipe").is_fifo()


@pytest.mark.bad_input
@pytest.mark.parametrize("link, target_is_dir", [("trajectory.h5", False), ("dumps", True),
                                                  ("dumps/grains.dump", False)])
def test_symlinks_inside_are_never_followed(link, target_is_dir, scene, tmp_path, capsys):
    d = silowf_run_dir(tmp_path / "run")
    outside = user_folder(tmp_path / "home", **{"thesis.h5": "precious", "data/grains.dump": "precious"})
    target = outside / ("data" if target_is_dir else "thesis.h5")
    if (d / link).is_dir():
        shutil.rmtree(d / link)
    elif (d / link).exists():
        (d / link).unlink()
    os.symlink(target, d / link)
    assert_refused(["run", scene, "-o", d, "--overwrite"], f"{link} (symbolic link)", capsys,
                   watch=[d, outside])


@pytest.mark.bad_input
@pytest.mark.parametrize("verb", ["run", "render"])
def test_output_is_a_file(verb, scene, tmp_path, capsys):
    f = user_folder(tmp_path / "h", **{"results": "mine"}) / "results"
    assert_refused([verb, scene, "-o", f, "--overwrite"], f"-o {f}: exists and is not a directory", capsys,
                   watch=[f])


@pytest.mark.bad_input
@pytest.mark.parametrize("dangling", [False, True], ids=["to-a-folder", "dangling"])
def test_output_is_a_symlink(dangling, scene, tmp_path, capsys):
    target = tmp_path / "elsewhere"
    if not dangling:
        silowf_run_dir(target)
    out = tmp_path / "out"
    os.symlink(target, out)
    assert_refused(["run", scene, "-o", out, "--overwrite"], f"-o {out}: is a symbolic link", capsys,
                   watch=[tmp_path])


@pytest.mark.bad_input
def test_output_below_a_file(scene, tmp_path, capsys):
    f = user_folder(tmp_path / "h", **{"notes": "mine"}) / "notes"
    assert_refused(["run", scene, "-o", f / "run"], "cannot create the folder or write in it", capsys,
                   watch=[tmp_path / "h"])


@pytest.mark.bad_input
@pytest.mark.parametrize("content", ["not json", '{"kind": "run"}', '{"kind": "thesis", "scene_hash": "x", '
                                     '"silowf_version": "0", "created_unix": 0}', "[]", "x" * 5000],
                         ids=["not-json", "missing-keys", "bad-kind", "not-a-mapping", "too-large"])
def test_forged_marker_content(content, scene, tmp_path, capsys):
    d = silowf_run_dir(tmp_path / "run")
    (d / MARKER).write_text(content)
    assert_refused(["run", scene, "-o", d, "--overwrite"], f"{MARKER} is not a marker silowf wrote", capsys,
                   watch=[d])


@pytest.mark.bad_input
@pytest.mark.parametrize("kind", ["folder", "symlink"])
def test_marker_that_is_not_a_file(kind, scene, tmp_path, capsys):
    d = silowf_run_dir(tmp_path / "run")
    real = (d / MARKER).read_text()
    (d / MARKER).unlink()
    if kind == "folder":
        (d / MARKER).mkdir()
    else:
        (tmp_path / "m.json").write_text(real)
        os.symlink(tmp_path / "m.json", d / MARKER)
    assert_refused(["run", scene, "-o", d, "--overwrite"], "is not a marker silowf wrote", capsys,
                   watch=[tmp_path])


@pytest.mark.bad_input
def test_hand_forged_marker_in_a_users_folder(scene, tmp_path, capsys):
    """A well-formed marker copied into someone's folder does not make their files silowf's."""
    home = user_folder(tmp_path / "home", **{"thesis.tex": "mine", "summary.json": "{}",
                                             "figures/fig1.png": "png"})
    (home / MARKER).write_text(json.dumps({"kind": "run", "scene_hash": "0" * 16, "silowf_version": "0.1.0",
                                           "created_unix": 0}))
    msg = assert_refused(["run", scene, "-o", home, "--overwrite"], "holds files silowf did not write", capsys,
                         watch=[home])
    assert "figures" in msg and "thesis.tex" in msg


@pytest.mark.bad_input
def test_live_run_is_not_overwritten(scene, tmp_path, capsys):
    d = silowf_run_dir(tmp_path / "run")
    (d / "summary.json").write_text(json.dumps({"status": "running", "pid": os.getpid(), "host": platform.node(),
                                                "started_unix": time.time()}))
    assert_refused(["run", scene, "-o", d, "--overwrite"], "a run is in progress there", capsys, watch=[d])


# ------------------------------------------------------------------------- read-only folders, as nobody
NOBODY = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups"]
_CHILD = r"""
import contextlib, io, sys, types
sys.path.insert(0, sys.argv[1])
from refusal import assert_refused

class Capsys:  # pytest's capsys, for a child process
    def __init__(self):
        self.out, self.err = io.StringIO(), io.StringIO()
    def readouterr(self):
        got = types.SimpleNamespace(out=self.out.getvalue(), err=self.err.getvalue())
        for s in (self.out, self.err):
            s.seek(0); s.truncate()
        return got

cap = Capsys()
with contextlib.redirect_stdout(cap.out), contextlib.redirect_stderr(cap.err):
    msg = assert_refused(sys.argv[3:], sys.argv[2], cap, watch=[])
print(msg)
"""


@pytest.fixture
def shared_tmp():
    """A folder the user nobody can enter (pytest's tmp_path is root's alone); removed afterwards."""
    if os.geteuid() != 0 or not shutil.which("setpriv"):
        pytest.skip("needs root and setpriv to act as the unprivileged user nobody")
    probe = subprocess.run([*NOBODY, sys.executable, "-c", "import sys; sys.path.insert(0, sys.argv[1]); "
                            "import refusal, silowf.cli", str(TESTS)], capture_output=True, text=True, timeout=120)
    if probe.returncode != 0:  # e.g. a checkout in a folder of mode 0700
        pytest.skip(f"the user nobody cannot import this checkout's tests and silowf: "
                    f"{(probe.stderr.strip().splitlines() or ['?'])[-1]}")
    d = Path(tempfile.mkdtemp(prefix="silowf-nobody-"))
    d.chmod(0o755)
    yield d
    shutil.rmtree(d)


def refused_as_nobody(shared: Path, argv: list, fragment: str, watch: list[Path]) -> str:
    """assert_refused run by the user nobody in a child; the watched paths are also compared from here."""
    scene = shared / "tiny.yaml"
    scene.write_text(json.dumps(TINY))
    scene.chmod(0o644)
    before = snapshot(watch)
    env = dict(os.environ, HOME=str(shared), SILOWF_CACHE_DIR=str(shared / "cache"))
    p = subprocess.run([*NOBODY, sys.executable, "-c", _CHILD, str(TESTS), fragment, *argv[:1], str(scene),
                        *map(str, argv[1:])], capture_output=True, text=True, cwd=shared, env=env, timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr
    assert snapshot(watch) == before
    return p.stdout


@pytest.mark.bad_input
def test_read_only_parent(shared_tmp):
    parent = user_folder(shared_tmp / "ro", **{"keep.txt": "mine"})
    parent.chmod(0o555)
    refused_as_nobody(shared_tmp, ["run", "-o", parent / "run"], "cannot create the folder or write in it",
                      [parent])


@pytest.mark.bad_input
def test_read_only_empty_output_folder(shared_tmp):
    out = shared_tmp / "out"
    out.mkdir()
    out.chmod(0o555)
    refused_as_nobody(shared_tmp, ["render", "-o", out], "cannot create the folder or write in it", [out])


@pytest.mark.bad_input
def test_read_only_run_dir_overwrite_removes_nothing(shared_tmp):
    d = silowf_run_dir(shared_tmp / "run")
    for p in (d, *[q for q in d.rglob("*") if q.is_dir()]):
        p.chmod(0o555)
    refused_as_nobody(shared_tmp, ["run", "-o", d, "--overwrite"], "(read-only); nothing removed", [d])


@pytest.mark.bad_input
def test_unreadable_output_folder(shared_tmp):
    d = user_folder(shared_tmp / "private", **{"diary.txt": "mine"})
    d.chmod(0o700)
    refused_as_nobody(shared_tmp, ["run", "-o", d, "--overwrite"], "cannot read the folder", [d])


# ------------------------------------------------------------------------------ the layout and the marker
def test_claim_writes_the_marker_first(tmp_path):
    m = claim(tmp_path / "new" / "run", RunKind.DECK, "ab" * 8)
    on_disk = json.loads((tmp_path / "new" / "run" / MARKER).read_text())
    assert on_disk == m.to_json() and on_disk["kind"] == "deck" and on_disk["scene_hash"] == "ab" * 8
    assert sorted(os.listdir(tmp_path / "new" / "run")) == [MARKER]


def test_overwrite_removes_exactly_the_layout(tmp_path):
    d = silowf_run_dir(tmp_path / "run")
    user_folder(d, **{".trajectory.h5.k2j3h4.tmp": "partial",  # left by a crash inside atomic_path
                      "restart_forced_liggghts_3664.data": "x"})  # LIGGGHTS stopped by a signal writes it
    assert foreign_entries(d) == []
    claim(d, RunKind.RUN, "fedcba9876543210", overwrite=True)
    assert sorted(os.listdir(d)) == [MARKER]
    assert json.loads((d / MARKER).read_text())["scene_hash"] == "fedcba9876543210"


def test_lammps_names_are_in_the_layout():
    assert {rundir.DECK_NAME, rundir.LAMMPS_PLAN, rundir.LAMMPS_LOG} <= rundir.LAYOUT.files
    assert rundir.LAMMPS_RAW_DIR in rundir.LAYOUT.folders


def test_lammps_input_fits_the_layout(tmp_path):
    from silowf.engines.lammps.deck import render_input
    from silowf.scene import scene_from_dict
    rods = {**TINY, "grains": {"shape": "rod", "aspect_ratio": 3, "spheres_per_rod": 3, "count": 20}}
    render_input(scene_from_dict(rods), tmp_path / "lmp")
    assert foreign_entries(tmp_path / "lmp") == []


@pytest.mark.parametrize("summary, expected", [
    ({"status": "running", "pid": 2 ** 22 + 12345, "host": platform.node(), "started_unix": 0.0},
     RunStatus.INTERRUPTED),  # no such process
    ({"status": "running", "pid": os.getpid(), "host": platform.node(), "started_unix": time.time() - 3e7},
     RunStatus.INTERRUPTED),  # the pid now belongs to a process started after the run
    ({"status": "running", "pid": os.getpid(), "host": platform.node(), "started_unix": time.time()},
     RunStatus.RUNNING),
    ({"status": "running", "pid": 1, "host": "another-host", "started_unix": 0.0}, RunStatus.RUNNING),
    ({"status": "finished"}, RunStatus.FINISHED),
    ({"status": "failed"}, RunStatus.FAILED),
    ({"status": "what"}, RunStatus.INTERRUPTED),
], ids=["dead-pid", "reused-pid", "alive", "other-host", "finished", "failed", "unknown"])
def test_effective_status(summary, expected):
    assert effective_status(summary) is expected
