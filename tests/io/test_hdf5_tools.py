"""trajectory.h5 and fields.h5 are readable by every HDF5 tool (issue #21-1): only gzip (deflate) and
shuffle filters, no LZF (an h5py-only filter h5dump/MATLAB/Julia/ParaView cannot decode); old LZF
trajectories are still read by silowf."""

from __future__ import annotations

import shutil
import subprocess

import h5py
import numpy as np
import pytest

from silowf.cli import main
from silowf.io import read_trajectory

H5DUMP = shutil.which("h5dump")
STANDARD_FILTERS = {h5py.h5z.FILTER_DEFLATE, h5py.h5z.FILTER_SHUFFLE, h5py.h5z.FILTER_FLETCHER32}


@pytest.fixture(scope="module")
def spheres_run(tmp_path_factory):
    """The real LIGGGHTS spheres run, converted by ``silowf parse`` (and coarse-grained)."""
    from dumphelp import DATA

    run = tmp_path_factory.mktemp("h5tools") / "spheres"
    shutil.copytree(DATA / "spheres", run)
    assert main(["parse", str(run)]) == 0
    return run


def _datasets(h5: h5py.File):
    out = []
    h5.visititems(lambda name, obj: out.append((name, obj)) if isinstance(obj, h5py.Dataset) else None)
    return out


def _filters(ds: h5py.Dataset) -> set[int]:
    dcpl = ds.id.get_create_plist()
    return {dcpl.get_filter(k)[0] for k in range(dcpl.get_nfilters())}


def _assert_standard_filters(path):
    with h5py.File(path, "r") as h5:
        sets = _datasets(h5)
        assert sets
        for name, ds in sets:
            assert ds.compression != "lzf", f"{path}:{name} is LZF-compressed"
            assert _filters(ds) <= STANDARD_FILTERS, f"{path}:{name} uses filters {_filters(ds)}"
            if ds.compression == "gzip" and ds.ndim and ds.size and name.split("/")[-1] in ("time", "step",
                                                                                           "present", "box",
                                                                                           "offset"):
                assert ds.shuffle and ds.compression_opts == 4, name


def test_no_dataset_of_trajectory_or_fields_uses_lzf(spheres_run, tmp_path):
    _assert_standard_filters(spheres_run / "trajectory.h5")
    with h5py.File(spheres_run / "trajectory.h5", "r") as h5:
        assert h5["frames/time"].compression == "gzip" and h5["contacts/offset"].compression == "gzip"
    out = tmp_path / "fields.h5"
    assert main(["fields", str(spheres_run), "-o", str(out), "--times", "0.1999",
                 "--width", "0.0008", "--spacing", "0.0005"]) == 0
    _assert_standard_filters(out)


@pytest.mark.skipif(H5DUMP is None, reason="h5dump not installed (apt-get install hdf5-tools)")
def test_h5dump_prints_the_frame_times(spheres_run):
    path = spheres_run / "trajectory.h5"
    res = subprocess.run([H5DUMP, "-m", "%.17g", "-d", "/frames/time", str(path)], capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    body = res.stdout.split("DATA {", 1)[1].split("}", 1)[0]
    vals = [float(v) for line in body.splitlines() if "):" in line for v in line.split("):", 1)[1].split(",")
            if v.strip()]
    with h5py.File(path, "r") as h5:
        t = h5["frames/time"][()]
    assert len(t) >= 2
    np.testing.assert_allclose(vals, t, rtol=1e-15)


def _rewrite_as_lzf(src, dst):
    """A copy of ``src`` where every chunked dataset is LZF-compressed (what silowf wrote before)."""
    with h5py.File(src, "r") as a, h5py.File(dst, "w") as b:
        def copy_attrs(s, d):
            for k, v in s.attrs.items():
                d.attrs[k] = v

        copy_attrs(a, b)

        def visit(name, obj):
            if isinstance(obj, h5py.Group):
                copy_attrs(obj, b.require_group(name))
                return
            kw = {}
            if obj.chunks is not None:
                kw = dict(chunks=obj.chunks, maxshape=obj.maxshape, compression="lzf")
            d = b.create_dataset(name, data=obj[()], **kw)
            copy_attrs(obj, d)

        a.visititems(visit)


def test_old_lzf_trajectory_is_still_read(spheres_run, tmp_path):
    old = tmp_path / "old_lzf.h5"
    _rewrite_as_lzf(spheres_run / "trajectory.h5", old)
    with h5py.File(old, "r") as h5:
        assert h5["frames/time"].compression == "lzf" and h5["frames/position"].compression == "lzf"
    new, lzf = read_trajectory(spheres_run / "trajectory.h5"), read_trajectory(old)
    assert lzf.n_frames == new.n_frames
    for name in ("time", "step", "present", "position", "velocity"):
        np.testing.assert_array_equal(lzf[name], new[name])
    np.testing.assert_array_equal(lzf.frame_contacts(1)["force"], new.frame_contacts(1)["force"])
