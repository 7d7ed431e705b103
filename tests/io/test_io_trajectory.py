"""Dumps -> trajectory.h5: the layout contract, mapping of rods/contacts, atomicity, robustness."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from dumphelp import ATOM_NAMES, dump_text, sphere_frames
from silowf.errors import DumpFormatError
from silowf.io import (
    TruncatedFrameWarning,
    convert_dumps,
    convert_run,
    iter_dump_frames,
    read_trajectory,
)

CONTRACT_FRAMES = ("step", "time", "position", "velocity", "angular_velocity", "present")
CONTRACT_GRAINS = ("id", "mass", "volume", "length", "diameter")
CONTRACT_CONTACTS = ("offset", "i", "j", "force", "contact_point", "wall")


def _check_layout(h5: h5py.File, rods: bool):
    a = h5.attrs
    assert a["format"] == "silowf-trajectory" and a["format_version"] == 1
    assert a["quaternion_convention"] == "wxyz"
    for k in ("scene_hash", "engine", "silowf_version", "source_files", "dropped_truncated_frames"):
        assert k in a
    F = h5["frames/step"].shape[0]
    N = h5["grains/id"].shape[0]
    assert h5["grains"].attrs["shape"] == ("rod" if rods else "sphere")
    for name in CONTRACT_GRAINS:
        assert h5["grains"][name].shape == (N,)
    assert h5["grains/id"].dtype == np.int64
    assert np.all(np.diff(h5["grains/id"][()]) > 0)
    shapes = {"step": (F,), "time": (F,), "position": (F, N, 3), "velocity": (F, N, 3),
              "angular_velocity": (F, N, 3), "present": (F, N)}
    if rods:
        shapes.update(axis=(F, N, 3), quaternion=(F, N, 4))
    else:
        assert "axis" not in h5["frames"] and "quaternion" not in h5["frames"]
    for name, shp in shapes.items():
        ds = h5["frames"][name]
        assert ds.shape == shp, name
        if name not in ("step", "time"):
            assert ds.chunks is not None and ds.compression in ("lzf", "gzip"), name
    assert h5["frames/step"].dtype == np.int64 and h5["frames/present"].dtype == bool
    if rods:
        assert h5["spheres/body"].dtype == np.int64
    for name, obj in h5.items():
        for dname, ds in obj.items():
            assert "unit" in ds.attrs, f"{name}/{dname}"


# ---------------------------------------------------------------- real LIGGGHTS output
def test_convert_real_rods_run(sample_run):
    run = sample_run("rods")
    out = convert_run(run)
    assert out == run / "trajectory.h5" and not (run / "trajectory.h5.tmp").exists()
    res = json.loads((run / "scene.resolved.json").read_text())
    with h5py.File(out) as h5:
        _check_layout(h5, rods=True)
        assert h5.attrs["scene_hash"] == "5be844eaed6313eb" and h5.attrs["engine"] == "liggghts"
        assert h5.attrs["dropped_truncated_frames"] == 0
    tr = read_trajectory(out)
    assert tr.n_frames == 2 and tr.n_grains == 250 and tr.shape == "rod"
    np.testing.assert_array_equal(tr["grains/id"], np.arange(1, 251))
    np.testing.assert_allclose(tr["grains/mass"], res["grains"]["mass_kg"])
    np.testing.assert_allclose(tr["grains/length"], 0.0072)
    np.testing.assert_allclose(tr["grains/diameter"], 0.0024)
    np.testing.assert_allclose(tr["grains/volume"], res["grains"]["volume_m3"])
    np.testing.assert_array_equal(tr["frames/step"], [22353, 22363])
    np.testing.assert_allclose(tr["frames/time"], tr["frames/step"] * res["deck"]["dt_s"])
    # body rows are unsorted in the local dump; check a few by their id
    bodies = list(iter_dump_frames(run / "dumps" / "bodies.dump",
                                   json.loads((run / "dumps" / "columns.json").read_text())["bodies"]))
    b0 = bodies[0]
    for r in (0, 17, 249):
        k = int(b0["id"][r]) - 1
        np.testing.assert_array_equal(tr["position"][0, k], [b0["x"][r], b0["y"][r], b0["z"][r]])
        np.testing.assert_array_equal(tr["angular_velocity"][0, k],
                                      [b0["omegax"][r], b0["omegay"][r], b0["omegaz"][r]])
    assert tr["present"].all()
    # unit axis == quaternion (w,x,y,z) applied to the template axis e_x
    q, ax = tr["quaternion"][0], tr["axis"][0]
    np.testing.assert_allclose(np.linalg.norm(ax, axis=1), 1.0, atol=1e-12)
    w, x, y, z = q.T
    ex = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)], 1)
    np.testing.assert_allclose(ex, ax, atol=1e-5)
    # sphere map: 3 spheres per rod, body COM = mean of its spheres
    body = tr.spheres["body"]
    assert tr.spheres["atom_id"].shape == (750,) and np.bincount(body).tolist() == [3] * 250
    atoms = next(iter_dump_frames(run / "dumps" / "grains.dump"))
    o = np.argsort(atoms["id"])
    sp = atoms.columns(["x", "y", "z"])[o]
    com = np.zeros((250, 3))
    np.add.at(com, body, sp / 3.0)
    np.testing.assert_allclose(com, tr["position"][0], atol=2e-6)
    # contacts: pair rows mapped through body ids, wall rows j = -1
    c = tr.frame_contacts(0)
    n_pairs = int((~c["wall"]).sum())
    assert n_pairs == 584 and int(c["wall"].sum()) == 225
    assert np.all(c["j"][c["wall"]] == -1) and np.all(c["j"][~c["wall"]] >= 0)
    np.testing.assert_array_equal(body[np.searchsorted(tr.spheres["atom_id"], c["atom_i"])], c["i"])
    assert np.all(c["i"][~c["wall"]] != c["j"][~c["wall"]])  # no intra-body pairs
    np.testing.assert_allclose(c["force"][0], [0.000165883, -6.22212e-05, 0.000367222])
    assert tr.contacts["offset"][0] == 0 and tr.contacts["offset"][-1] == tr.contacts["i"].shape[0]
    assert tr.timeseries is not None and tr.timeseries["time_s"].shape == (199,)


def test_convert_real_spheres_run(sample_run):
    run = sample_run("spheres")
    out = convert_run(run)
    with h5py.File(out) as h5:
        _check_layout(h5, rods=False)
        assert "spheres" not in h5
    tr = read_trajectory(out)
    assert tr.n_grains == 300 and tr.shape == "sphere"
    np.testing.assert_allclose(tr["grains/length"], tr["grains/diameter"])
    c = tr.frame_contacts(1)
    pairs = ~c["wall"]
    np.testing.assert_array_equal(tr["grains/id"][c["i"][pairs]], c["atom_i"][pairs])
    np.testing.assert_array_equal(tr["grains/id"][c["j"][pairs]], c["atom_j"][pairs])


def test_read_trajectory_frame_slice(sample_run):
    run = sample_run("rods")
    full = read_trajectory(convert_run(run))
    part = read_trajectory(run / "trajectory.h5", frames=slice(1, 2))
    assert part.n_frames == 1
    np.testing.assert_array_equal(part["position"][0], full["position"][1])
    np.testing.assert_array_equal(part.frame_contacts(0)["i"], full.frame_contacts(1)["i"])
    nocont = read_trajectory(run / "trajectory.h5", contacts=False)
    assert nocont.contacts is None


# ---------------------------------------------------------------- synthetic: exact roundtrip
def test_synthetic_roundtrip_and_grains_leaving(write_dump, tmp_path):
    frames = sphere_frames(n=30, nframes=5, leave=4, seed=7)
    p = write_dump("grains.dump", frames)
    out = convert_dumps([p], tmp_path / "t.h5", resolved={"deck": {"dt_s": 1e-5},
                                                            "scene": {"engine": "lammps"}})
    tr = read_trajectory(out)
    assert tr.n_frames == 5 and tr.n_grains == 30
    assert tr.attrs["engine"] == "lammps"
    np.testing.assert_allclose(tr["time"], np.array([1000, 1100, 1200, 1300, 1400]) * 1e-5)
    for f, (_, arr) in enumerate(frames):
        ids = arr[:, 0].astype(int)
        k = ids - 1
        np.testing.assert_array_equal(tr["position"][f, k], arr[:, 2:5])
        np.testing.assert_array_equal(tr["velocity"][f, k], arr[:, 5:8])
        np.testing.assert_array_equal(tr["angular_velocity"][f, k], arr[:, 8:11])
        assert tr["present"][f].sum() == len(ids)
        gone = np.setdiff1d(np.arange(30), k)
        assert not tr["present"][f, gone].any()
        assert np.isnan(tr["position"][f, gone]).all()
    # no scene file: sizes from the dump (radius, mass columns)
    np.testing.assert_allclose(tr["grains/diameter"], 0.0024)
    np.testing.assert_allclose(tr["grains/mass"], 8.1e-6)
    np.testing.assert_allclose(tr["grains/volume"], np.pi / 6 * 0.0024**3)


def test_lammps_style_unwrapped_columns_without_trailing_space(write_dump, tmp_path):
    names = ["id", "type", "xu", "yu", "zu", "vx", "vy", "vz"]
    frames = [(s, a[:, :8]) for s, a in sphere_frames(n=8, nframes=2)]
    p = write_dump("atoms.dump", frames, names, trailing=False)
    tr = read_trajectory(convert_dumps([p], tmp_path / "t.h5"))
    k = frames[1][1][:, 0].astype(int) - 1
    np.testing.assert_array_equal(tr["position"][1, k], frames[1][1][:, 2:5])
    assert np.isnan(tr["angular_velocity"]).all()
    assert np.isnan(tr["time"]).all()  # no dt known


# ---------------------------------------------------------------- robustness
def _good_run(tmp_path, nframes=4):
    run = tmp_path / "run"
    (run / "dumps").mkdir(parents=True)
    frames = sphere_frames(n=10, nframes=nframes, seed=1)
    (run / "dumps" / "grains.dump").write_bytes(dump_text(frames, ATOM_NAMES))
    pairs = []
    for s, arr in frames:
        ids = np.sort(arr[:, 0])
        ct = np.column_stack([np.zeros((3, 6)), ids[:3], ids[3:6], np.zeros(3), np.ones((3, 3)),
                              np.zeros((3, 3))])
        pairs.append((s, ct))
    cols = {"contacts": ["x_i", "y_i", "z_i", "x_j", "y_j", "z_j", "id_i", "id_j", "periodic",
                         "fx", "fy", "fz", "cx", "cy", "cz"]}
    (run / "dumps" / "columns.json").write_text(json.dumps(cols))
    (run / "dumps" / "contacts.dump").write_bytes(
        dump_text(pairs, [f"c_contacts[{k}]" for k in range(1, 16)], kind="entries"))
    return run, frames, pairs


def test_truncated_last_frame_in_one_file_is_dropped_everywhere(tmp_path):
    run, frames, _ = _good_run(tmp_path)
    c = run / "dumps" / "contacts.dump"
    c.write_bytes(c.read_bytes()[:-10])
    with pytest.warns(TruncatedFrameWarning):
        out = convert_run(run)
    tr = read_trajectory(out)
    assert tr.n_frames == 3
    assert tr.attrs["dropped_truncated_frames"] == 2  # the cut contacts frame + its grain frame
    detail = json.loads(tr.attrs["dropped_truncated_frames_detail"])
    assert {d["step"] for d in detail} == {1300}
    assert tr.contacts["offset"].tolist() == [0, 3, 6, 9]


def test_failed_conversion_leaves_previous_file_untouched(tmp_path):
    run, _, _ = _good_run(tmp_path)
    out = convert_run(run)
    before = out.read_bytes()
    g = run / "dumps" / "grains.dump"
    data = g.read_bytes()
    k = data.find(b"ITEM: TIMESTEP\n1200")
    row = data.find(b"\n", data.find(b"ITEM: ATOMS", k)) + 1
    g.write_bytes(data[:row] + b"oops " + data[row + 5:])
    with pytest.raises(DumpFormatError, match=r"grains.dump: frame 2 \(timestep 1200\), line \d+"):
        convert_run(run)
    assert out.read_bytes() == before
    assert not (run / "trajectory.h5.tmp").exists()


def test_step_mismatch_between_files(tmp_path):
    run, frames, pairs = _good_run(tmp_path)
    pairs[2] = (pairs[2][0] + 1, pairs[2][1])
    (run / "dumps" / "contacts.dump").write_bytes(
        dump_text(pairs, [f"c_contacts[{k}]" for k in range(1, 16)], kind="entries"))
    with pytest.raises(DumpFormatError, match=r"contacts.dump: frame 2 \(timestep 1201\).*does not match"):
        convert_run(run)


def test_unknown_contact_id(tmp_path):
    run, frames, pairs = _good_run(tmp_path)
    pairs[1][1][2, 7] = 99
    (run / "dumps" / "contacts.dump").write_bytes(
        dump_text(pairs, [f"c_contacts[{k}]" for k in range(1, 16)], kind="entries"))
    with pytest.raises(DumpFormatError, match=r"frame 1 \(timestep 1100\), line (\d+): id out of range: id_j = 99") as ei:
        convert_run(run)
    line = int(ei.value.args[0].split("line ")[1].split(":")[0])
    text = (run / "dumps" / "contacts.dump").read_text().splitlines()
    assert " 99 " in text[line - 1]


def test_new_grain_id_in_later_frame(write_dump, tmp_path):
    """A grain that appears later (insertion) joins the grain set, absent before (test_insertion.py)."""
    frames = sphere_frames(n=5, nframes=3)
    old = int(frames[2][1][1, 0])
    frames[2][1][1, 0] = 77
    p = write_dump("grains.dump", frames)
    tr = read_trajectory(convert_dumps([p], tmp_path / "t.h5"))
    assert list(tr.grains["id"]) == [1, 2, 3, 4, 5, 77]
    assert tr.frames["present"][:, 5].tolist() == [False, False, True]
    assert tr.frames["present"][:, old - 1].tolist() == [True, True, False]


def test_local_dump_without_columns_is_rejected(tmp_path):
    run, _, _ = _good_run(tmp_path)
    (run / "dumps" / "columns.json").unlink()
    with pytest.raises(DumpFormatError, match="columns.json"):
        convert_run(run)


def test_not_a_trajectory(tmp_path):
    p = tmp_path / "x.h5"
    with h5py.File(p, "w") as h5:
        h5["a"] = 1
    with pytest.raises(DumpFormatError, match="not a silowf trajectory"):
        read_trajectory(p)
    q = tmp_path / "y.h5"
    q.write_text("hello")
    with pytest.raises(DumpFormatError, match="not a readable HDF5"):
        read_trajectory(q)


def test_run_without_dumps(tmp_path):
    with pytest.raises(DumpFormatError, match="no dumps"):
        convert_run(tmp_path)


@pytest.mark.parametrize("chunk", [1, 3])
def test_nan_chunk_policy_roundtrips_exactly(tmp_path, chunk):
    from silowf.io.h5append import Appender as _Appender

    rng = np.random.default_rng(2)
    N = 1000
    frames = []
    for present_frac in [1.0, 0.9, 0.5, 0.2, 0.0, 0.05, 1.0]:
        a = rng.normal(size=(N, 3))
        a[rng.random(N) >= present_frac] = np.nan
        frames.append(a)
    p = tmp_path / "x.h5"
    with h5py.File(p, "w") as h5:
        app = _Appender(h5, "position", (N, 3), np.float64, chunk, "gzip", "m", np.nan,
                        nan_policy=True)
        for a in frames:
            app.append(a[None])
        app.flush()
    with h5py.File(p) as h5:
        ds = h5["position"]
        assert ds.compression == "gzip" and ds.chunks == (chunk, N, 3)
        np.testing.assert_array_equal(ds[()], np.stack(frames))
        if chunk == 1:
            # the all-NaN frame is not stored; noisy frames are stored raw (not smaller)
            assert ds.id.get_num_chunks() == len(frames) - 1
            info = ds.id.get_chunk_info_by_coord((0, 0, 0))
            assert info.filter_mask == 1 and info.size == N * 3 * 8
            assert ds.id.get_chunk_info_by_coord((5, 0, 0)).filter_mask == 0


def test_detached_spheres_of_a_deleted_body_are_dropped(sample_run):
    # LIGGGHTS lists contacts between the spheres of a body that is being deleted (below the orifice)
    # with ms_id = -1 -1; they are not grain contacts and must not stop the conversion.
    run = sample_run("rods")
    path = run / "dumps" / "contacts.dump"
    lines = path.read_text().splitlines(keepends=True)
    heads = [k for k, ln in enumerate(lines) if ln.startswith("ITEM: NUMBER OF ENTRIES")]
    n0 = int(lines[heads[0] + 1])
    lines[heads[0] + 1] = f"{n0 + 1}\n"
    first_row = heads[0] + 7
    detached = "0 0 -0.02 0 0 -0.0224 1 2 0 1e-16 0 0 0 0 -0.0212 -1 -1 \n"
    lines.insert(first_row, detached)
    path.write_text("".join(lines))
    out = convert_run(run)
    with h5py.File(out) as h5:
        assert h5.attrs["dropped_detached_sphere_contacts"] == 1
        off = h5["contacts/offset"][()]
        wall = h5["contacts/wall"][off[0]:off[1]]
        assert np.count_nonzero(~wall) == n0  # exactly the real pair contacts of frame 0 remain
        assert np.all(h5["contacts/i"][()] >= 0)


def _mol_minus_one(dump, frame: int, n: int) -> list[int]:
    """Set mol = -1 (LIGGGHTS: the sphere's body is being removed) on the first ``n`` atoms of frame
    ``frame`` of a real multisphere atom dump; returns their atom ids."""
    blocks = ["ITEM: TIMESTEP\n" + b for b in dump.read_text().split("ITEM: TIMESTEP\n")[1:]]
    lines = blocks[frame].splitlines(keepends=True)
    first = next(k for k, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS")) + 1
    ids = []
    for k in range(first, first + n):
        parts = lines[k].split(" ")
        assert parts[1] != "-1"
        parts[1] = "-1"
        ids.append(int(parts[0]))
        lines[k] = " ".join(parts)
    blocks[frame] = "".join(lines)
    dump.write_text("".join(blocks))
    return ids


def test_atoms_of_a_body_being_removed_are_dropped_from_their_frame(sample_run, tmp_path):
    # issue #21-4: a multisphere atom dump converted on its own (each sphere a grain) with mol = -1 rows
    run = sample_run("rods")
    dump = run / "dumps" / "grains.dump"
    ids = _mol_minus_one(dump, 1, 3)
    tr = read_trajectory(convert_dumps([dump], tmp_path / "t.h5"))
    rows = np.searchsorted(tr["grains/id"], ids)
    assert tr.attrs["dropped_detached_atoms"] == 3
    assert tr["present"][0, rows].all() and not tr["present"][1, rows].any()
    assert np.isnan(tr["position"][1, rows]).all()
    assert tr["present"][1].sum() == tr.n_grains - 3


def test_spheres_of_a_body_being_removed_in_the_map_frame(sample_run):
    # the sphere -> body map comes from the first atom frame: its mol = -1 spheres map to no body
    run = sample_run("rods")
    ids = _mol_minus_one(run / "dumps" / "grains.dump", 0, 3)
    tr = read_trajectory(convert_run(run))
    s = np.searchsorted(tr["spheres/atom_id"], ids)
    assert (tr["spheres/body"][s] == -1).all() and (np.delete(tr["spheres/body"], s) >= 0).all()
    assert tr.attrs["dropped_detached_sphere_contacts"] > 0
    c = tr.contacts
    assert (c["i"] >= 0).all() and not np.isin(c["atom_i"], ids).any() and not np.isin(c["atom_j"], ids).any()
    assert np.isfinite(tr["grains/diameter"]).all()
