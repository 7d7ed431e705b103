"""``silowf export`` without a viewer: what it writes, which frames, and its -o folder rules.

The files' contents are read back with h5py (``particles.h5``) and with a VTK XML decoder written from the
format's definition (base64 of a UInt64 byte count and little-endian values); ParaView's own reading is
``test_export_paraview.py``.
"""

from __future__ import annotations

import base64
import json
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest
from exporthelp import DATA, RZ_FIELDS, XYZ_FIELDS
from refusal import assert_refused, snapshot

import silowf
from silowf.cli import main
from silowf.errors import InputError
from silowf.export import export
from silowf.export.frames import select_frames
from silowf.export.vtkxml import write_pvd
from silowf.rundir import EXPORT_MANIFEST, TRAJECTORY

_TYPES = {"Float64": "<f8", "Int64": "<i8", "UInt8": "u1"}


def vtk_arrays(path: Path) -> dict[str, np.ndarray]:
    """Every DataArray of a VTK XML file (inline binary, UInt64 header) by name, shaped (n, components)."""
    out = {}
    for da in ET.parse(path).getroot().iter("DataArray"):
        raw = base64.b64decode(da.text)
        n = int(np.frombuffer(raw[:8], "<u8")[0])
        a = np.frombuffer(raw[8:8 + n], _TYPES[da.get("type")])
        k = int(da.get("NumberOfComponents", "1"))
        out[da.get("Name")] = a.reshape(-1, k) if k > 1 else a
    return out


def pvd_entries(path: Path) -> list[tuple[float, str]]:
    return [(float(d.get("timestep")), d.get("file")) for d in ET.parse(path).getroot().iter("DataSet")]


def no_staging_left(parent: Path) -> bool:
    return not [p for p in os.listdir(parent) if p.endswith(".export-tmp")]


@pytest.fixture(scope="module")
def traj(rod_run):
    with h5py.File(rod_run / TRAJECTORY, "r") as f:
        return {k: f[f"frames/{k}"][()] for k in ("time", "present", "position", "quaternion")} | {
            "id": f["grains/id"][()]}


@pytest.mark.slow
def test_export_of_a_run_writes_particles_fields_and_a_manifest(rod_run, traj, tmp_path, capsys):
    out = tmp_path / "vis"
    assert main(["export", str(rod_run), "-o", str(out)]) == 0
    assert "particles: 6 frames" in capsys.readouterr().out
    manifest = json.loads((out / EXPORT_MANIFEST).read_text())
    on_disk = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    assert sorted(manifest["files"]) == [f for f in on_disk if f != EXPORT_MANIFEST]
    assert {"particles.xdmf", "particles.h5", "particles.pvd", "rz.pvd", "xyz.pvd"} <= set(on_disk)
    F = traj["time"].size
    assert [t for t, _ in pvd_entries(out / "particles.pvd")] == traj["time"].tolist()
    with h5py.File(out / "particles.h5", "r") as h5:
        for k in range(F):
            g = h5[f"frames/{k:06d}"]
            keep = traj["present"][k]
            np.testing.assert_array_equal(g["position"][()], traj["position"][k][keep])
            np.testing.assert_array_equal(g["id"][()], traj["id"][keep])
            assert g.attrs["time_s"] == traj["time"][k] and g["velocity"].attrs["unit"] == "m/s"
    last = vtk_arrays(out / "particles" / f"frame_{F - 1:06d}.vtp")
    keep = traj["present"][F - 1]
    assert keep.sum() < keep.size  # grains have left: only the present ones are points
    np.testing.assert_array_equal(last["Points"], traj["position"][F - 1][keep])
    np.testing.assert_array_equal(last["quaternion"], traj["quaternion"][F - 1][keep])
    np.testing.assert_array_equal(last["connectivity"], np.arange(keep.sum()))
    assert last["TimeValue"][0] == traj["time"][F - 1]
    umask = os.umask(0)
    os.umask(umask)
    assert (out.stat().st_mode & 0o777) == 0o777 & ~umask  # a new folder's mode, not the staging folder's 0700
    assert no_staging_left(tmp_path)


@pytest.mark.slow
def test_rz_vectors_are_in_plane_and_theta_is_a_scalar(rod_run, tmp_path):
    export(rod_run / RZ_FIELDS, tmp_path / "f")
    with h5py.File(rod_run / RZ_FIELDS, "r") as h5:
        g = h5[f"snapshots/{h5.attrs['snapshots'][0]}"]
        wall = g["wall_force_density"][()].reshape(-1, 3)
        name = g.name.rsplit("/", 1)[1]
    a = vtk_arrays(tmp_path / "f" / "rz" / f"{name}.vti")
    np.testing.assert_array_equal(a["wall_force_density"], np.column_stack([wall[:, 0], 0 * wall[:, 0], wall[:, 2]]))
    np.testing.assert_array_equal(a["wall_force_density_theta"], wall[:, 1])
    assert not (tmp_path / "f" / "particles.pvd").exists()  # a fields file alone: no particles


def test_frames_selects_and_orders(rod_run, traj, tmp_path):
    r = export(rod_run / TRAJECTORY, tmp_path / "sel", formats=["vtp"], frames="1:5:2")
    assert r.frames == (1, 3) and r.times_s == tuple(traj["time"][[1, 3]])
    assert r.points == tuple(int(traj["present"][k].sum()) for k in (1, 3))
    assert sorted(p.name for p in (tmp_path / "sel" / "particles").iterdir()) == ["frame_000001.vtp",
                                                                                  "frame_000003.vtp"]
    assert not (tmp_path / "sel" / "particles.xdmf").exists()


def test_snapshots_at_one_time_are_parts_of_one_time_step(tmp_path):
    """Bed fractions a residual heap never reached are all shown at its lowest bed, i.e. at the same time."""
    write_pvd(tmp_path / "f.pvd", [(0.5, "a.vti"), (0.5, "b.vti"), (0.7, "c.vti")])
    rows = [(d.get("timestep"), d.get("part"), d.get("file")) for d in ET.parse(tmp_path / "f.pvd").iter("DataSet")]
    assert rows == [("0.5", "0", "a.vti"), ("0.5", "1", "b.vti"), ("0.69999999999999996", "0", "c.vti")]


@pytest.mark.parametrize("spec, frames", [(None, [0, 1, 2, 3, 4, 5]), ("2:", [2, 3, 4, 5]), (":2", [0, 1]),
                                          ("::3", [0, 3]), ("-1", [5]), ("5,0,2", [0, 2, 5]), (" 4 ", [4])])
def test_select_frames(spec, frames):
    assert select_frames(spec, 6) == frames


@pytest.mark.parametrize("spec, says", [("abc", "allowed: START:STOP"), ("1:2:3:4", "allowed"), ("::0", "allowed"),
                                        ("::-1", "allowed"), ("6", "frame 6 does not exist"),
                                        ("-7", "frame -7 does not exist"), ("4:2", "selects no frame"),
                                        ("1,1", "names a frame twice"), ("1.5", "allowed"), ("", "allowed")])
def test_select_frames_refuses(spec, says):
    with pytest.raises(InputError, match="--frames") as e:
        select_frames(spec, 6)
    assert says in str(e.value)


def test_spheres_from_liggghts_dumps(sphere_trajectory, tmp_path):
    r = export(sphere_trajectory, tmp_path / "s", formats=["xdmf"])
    with h5py.File(sphere_trajectory, "r") as f:
        diameter, present = f["grains/diameter"][()], f["frames/present"][()]
    assert r.points == tuple(int(p.sum()) for p in present)
    with h5py.File(tmp_path / "s" / "particles.h5", "r") as h5:
        g = h5["frames/000000"]
        assert "axis" not in g and "quaternion" not in g  # spheres carry no orientation
        np.testing.assert_array_equal(g["radius"][()], 0.5 * diameter[present[0]])
        np.testing.assert_array_equal(g["length"][()], g["diameter"][()])  # L = d for spheres


def test_dumps_without_time_are_exported_on_their_timesteps(tmp_path):
    """A loose dump converted without a scene has no time (NaN): the timestep numbers stand in."""
    h5 = tmp_path / "loose.h5"
    assert main(["parse", str(DATA / "spheres" / "dumps" / "grains.dump"), "-o", str(h5)]) == 0
    with h5py.File(h5, "r") as f:
        assert np.isnan(f["frames/time"][()]).all()
        steps = f["frames/step"][()].astype(float).tolist()
    r = export(h5, tmp_path / "vis", formats=["vtp"])
    assert list(r.times_s) == steps == [t for t, _ in pvd_entries(tmp_path / "vis" / "particles.pvd")]


def test_h5md_maps_the_trajectory_with_fill_ids_and_shared_clocks(rod_run, traj, tmp_path):
    export(rod_run / TRAJECTORY, tmp_path / "m", formats=["h5md"], frames="1:")
    with h5py.File(tmp_path / "m" / "particles.h5md", "r") as h5:
        assert list(h5["h5md"].attrs["version"]) == [1, 1] and h5["h5md/modules/units"].attrs["system"] == "SI"
        g = h5["particles/grains"]
        np.testing.assert_array_equal(g["position/time"][()], traj["time"][1:])
        assert g["position/time"].attrs["unit"] == "s" and g["velocity/value"].attrs["unit"] == "m s-1"
        for element in ("velocity", "angular_velocity", "axis", "orientation", "id", "box/edges"):
            assert g[f"{element}/step"] == g["position/step"] and g[f"{element}/time"] == g["position/time"]
        ids, pos = g["id/value"][()], g["position/value"][()]
        present = traj["present"][1:]
        np.testing.assert_array_equal(ids, np.where(present, traj["id"][None, :], -1))  # -1: not in that frame
        np.testing.assert_array_equal(pos[present], traj["position"][1:][present])
        assert np.isnan(pos[~present]).all() and (~present).any()
        np.testing.assert_array_equal(g["orientation/value"][()][present], traj["quaternion"][1:][present])
        assert [b.decode() for b in g["box"].attrs["boundary"]] == ["none"] * 3 and g["mass"].attrs["unit"] == "kg"
    assert not (tmp_path / "m" / "particles.pvd").exists()


def test_a_second_export_replaces_only_its_own_files(rod_run, tmp_path):
    out = tmp_path / "vis"
    export(rod_run / TRAJECTORY, out)
    assert (out / "particles.xdmf").is_file()
    export(rod_run / TRAJECTORY, out, formats=["vtp"], frames="0")
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*")) == [
        EXPORT_MANIFEST, "particles", "particles.pvd", "particles/frame_000000.vtp"]  # stale frames removed
    assert no_staging_left(tmp_path)


@pytest.mark.fault
def test_failed_export_leaves_the_folder_as_it_was(rod_run, tmp_path, monkeypatch):
    out = tmp_path / "vis"
    export(rod_run / TRAJECTORY, out, formats=["vtp"])
    before = snapshot([out])

    def full_disk(*args, **kw):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("silowf.export.vtp.write_pvd", full_disk)
    with pytest.raises(OSError):
        export(rod_run / TRAJECTORY, out, formats=["vtp", "xdmf"])
    assert snapshot([out]) == before and no_staging_left(tmp_path)


@pytest.mark.bad_input
def test_refuses_a_folder_with_foreign_files(rod_run, tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("not silowf's\n")
    assert_refused(["export", rod_run, "-o", out], "not empty and not a folder silowf export wrote", capsys,
                   watch=[tmp_path])


@pytest.mark.bad_input
def test_refuses_a_file_added_to_an_earlier_export(rod_run, tmp_path, capsys):
    out = tmp_path / "vis"
    export(rod_run / TRAJECTORY, out, formats=["vtp"], frames="0")
    (out / "particles" / "my_notes.txt").write_text("mine\n")
    (out / "extra").mkdir()
    msg = assert_refused(["export", rod_run, "-o", out], "holds files silowf export did not write", capsys,
                         watch=[tmp_path])
    assert "particles/my_notes.txt" in msg and "extra/" in msg


@pytest.mark.bad_input
def test_refuses_a_manifest_it_did_not_write(rod_run, tmp_path, capsys):
    out = tmp_path / "vis"
    out.mkdir()
    (out / EXPORT_MANIFEST).write_text('{"kind": "export", "files": ["../../etc/passwd"]}')
    assert_refused(["export", rod_run, "-o", out], f"{EXPORT_MANIFEST} is not a manifest silowf export wrote",
                   capsys, watch=[tmp_path])


@pytest.mark.bad_input
@pytest.mark.parametrize("args, says", [
    (["--frames", "9"], "--frames '9': frame 9 does not exist (the trajectory has 6 frames"),
    (["--frames", "x:y"], "--frames 'x:y': allowed: START:STOP[:STEP]"),
    (["--format", "vtk"], "--format: invalid choice: 'vtk'"),
])
def test_refuses_bad_options(rod_run, tmp_path, capsys, args, says):
    assert_refused(["export", rod_run, "-o", tmp_path / "vis", *args], says, capsys, watch=[tmp_path])


@pytest.mark.bad_input
def test_refuses_bad_sources_and_targets(rod_run, tmp_path, capsys):
    plain = tmp_path / "plain.h5"
    with h5py.File(plain, "w") as h5:
        h5["x"] = np.arange(3)
    empty_dir = tmp_path / "empty"
    empty_dir.mkdir()
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    link = tmp_path / "link"
    link.symlink_to(empty_dir)
    broken = tmp_path / "broken.h5"
    with h5py.File(rod_run / RZ_FIELDS, "r") as src, h5py.File(broken, "w") as dst:
        dst.attrs.update(src.attrs)  # the fields format and snapshot list, without the snapshots
    cases = [([tmp_path / "nope", "-o", tmp_path / "o"], "no such run directory or file"),
             ([plain, "-o", tmp_path / "o"], "not a silowf trajectory"),
             ([empty_dir, "-o", tmp_path / "o"], f"has no {TRAJECTORY} and no fields file"),
             ([rod_run / RZ_FIELDS, "-o", tmp_path / "o", "--frames", "0"], "has no trajectory (only fields)"),
             ([broken, "-o", tmp_path / "o"], "not a complete fields file of 'silowf fields'"),
             ([rod_run, "-o", a_file], "exists and is not a directory"),
             ([rod_run, "-o", link], "is a symbolic link")]
    for argv, says in cases:
        assert_refused(["export", *argv], says, capsys, watch=[tmp_path])


def test_public_api_exports(rod_run, tmp_path):
    r = silowf.export_for_paraview(rod_run / XYZ_FIELDS, tmp_path / "x")
    assert isinstance(r, silowf.ExportResult) and r.frames == () and len(r.snapshots["xyz"]) == 1
    assert (tmp_path / "x" / "xyz.pvd").resolve() in r.files and all(f.is_file() for f in r.files)
