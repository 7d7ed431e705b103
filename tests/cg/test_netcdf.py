"""``silowf fields --format netcdf``: CF-1.8 netCDF that ``xarray.open_dataset`` opens (issue #21-2), with
named dims, SI units, the HDF5 values unchanged and the grains' mass as the integral of rho."""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

import cg
from cg.netcdf import LONG_NAMES, write_netcdf
from silowf.cli import main
from silowf.io import read_trajectory

xr = pytest.importorskip("xarray")

SPHERES = Path(__file__).resolve().parents[1] / "data" / "liggghts" / "spheres"


@pytest.fixture(scope="module")
def real_fields(tmp_path_factory):
    """The real LIGGGHTS spheres run: ``silowf parse``, then ``silowf fields --format netcdf``."""
    run = tmp_path_factory.mktemp("nc") / "spheres"
    shutil.copytree(SPHERES, run)
    assert main(["parse", str(run)]) == 0
    assert main(["fields", str(run), "--times", "0.1999,0.1953", "--width", "0.0008", "--spacing", "0.0005",
                 "--format", "netcdf"]) == 0
    return run


def test_netcdf_dims_units_and_values_equal_the_hdf5_fields(real_fields):
    nc, h5p = real_fields / "fields.nc", real_fields / "fields.h5"
    assert nc.is_file() and h5p.is_file() and (real_fields / "fields.xdmf").is_file()
    with xr.open_dataset(nc) as ds, h5py.File(h5p, "r") as h5:
        assert ds.attrs["Conventions"] == "CF-1.8"
        names = [str(s) for s in h5.attrs["snapshots"]]
        assert list(ds["snapshot"].values) == names
        assert ds.sizes["time"] == 2 and ds["time"].attrs["units"] == "s"
        np.testing.assert_array_equal(ds["time"].values, [h5[f"snapshots/{n}"].attrs["time_s"] for n in names])
        assert ds["r"].attrs["units"] == "m" and ds["z"].attrs["units"] == "m"
        assert list(ds["component"].values) == ["r", "z"]
        assert list(ds["component_i"].values) == ["r", "theta", "z"]
        assert ds["density"].dims == ("time", "z", "r") and ds["density"].attrs["units"] == "kg m^-3"
        assert ds["velocity"].dims == ("time", "z", "r", "component")
        assert ds["velocity"].attrs["units"] == "m s^-1" and ds["velocity_theta"].dims == ("time", "z", "r")
        assert ds["contact_stress"].dims == ("time", "z", "r", "component_i", "component_j")
        assert ds["contact_stress"].attrs["units"] == "Pa"
        for n, v in ds.data_vars.items():
            if n not in ("time_bnds", "snapshot"):  # bounds inherit the coordinate's attrs (CF 7.1)
                assert "units" in v.attrs and "long_name" in v.attrs, n
        assert ds["time"].attrs["bounds"] == "time_bnds" and ds["density"].attrs["cell_measures"]
        for k, n in enumerate(names):
            g = h5[f"snapshots/{n}"]
            np.testing.assert_array_equal(ds["r"].values, g["grid/r"][()])
            np.testing.assert_array_equal(ds["z"].values, g["grid/z"][()])
            for name in LONG_NAMES:
                if name not in g:
                    continue
                a = g[name][()]
                v = ds[name].isel(time=k).values
                if a.ndim == 3:  # (nz, nr, 3) cylindrical (r, theta, z): in-plane + azimuthal variable
                    np.testing.assert_array_equal(v, a[..., [0, 2]])
                    np.testing.assert_array_equal(ds[name + "_theta"].isel(time=k).values, a[..., 1])
                else:
                    np.testing.assert_array_equal(v, a, err_msg=name)


def test_rho_integrates_to_the_grains_mass(real_fields, tmp_path):
    """On a (r, z) grid that holds every grain's kernel support (the run's fields grid stops at the silo
    wall, where part of the kernel mass of the grains at the wall lies outside it), 2 pi sum rho r dr dz
    over the netCDF grid is the grains' total mass in the frame, within test_integrals' tolerance."""
    tr = read_trajectory(real_fields / "trajectory.h5")
    f = 1
    pos, vel = tr["position"][f], tr["velocity"][f]
    ok = tr["present"][f] & np.isfinite(pos[:, 2])
    m, vol = tr.grains["mass"][ok], tr.grains["volume"][ok]
    w = 0.0008
    k = cg.Kernel("gaussian", w, 4.0)
    reach = k.cutoff + w
    r_max = float(np.hypot(pos[ok, 0], pos[ok, 1]).max()) + reach
    g = cg.AxisymmetricGrid.from_spacing(r_max, pos[ok, 2].min() - reach, pos[ok, 2].max() + reach, w / 4)
    fl = cg.CoarseGraining(g, k).compute(pos[ok], vel[ok], m, vol, time=float(tr["time"][f]))
    fl.to_hdf5(tmp_path / "f.h5")
    with xr.open_dataset(write_netcdf(tmp_path / "f.h5")) as ds:
        rho = ds["density"].isel(time=0)
        M = float((rho * ds["cell_volume"]).sum())  # CF cell measure = the grid's quadrature weights
        assert abs(M / m.sum() - 1) < 3e-5  # test_integrals: gaussian, cutoff 4 w, h = w/4
        assert M == pytest.approx(float(fl.integrate("density")), rel=1e-12)
        dr, dz = float(ds["r"][1] - ds["r"][0]), float(ds["z"][1] - ds["z"][0])
        M_mid = float((rho * 2 * np.pi * ds["r"] * dr * dz).sum())  # plain midpoint rule, no axis correction
        assert abs(M_mid / m.sum() - 1) < 1e-4


def test_netcdf_refuses_an_nc_output_name(real_fields, tmp_path, capsys):
    assert main(["fields", str(real_fields), "-o", str(tmp_path / "x.nc"), "--format", "netcdf"]) == 2
    assert "give the .h5 file name" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())  # refused before anything is written


@pytest.mark.bad_input
@pytest.mark.parametrize("name", ["mine.h5", "mine.xdmf", "mine.nc"])
def test_fields_never_replaces_a_users_file(real_fields, tmp_path, capsys, name):
    """-o over (or beside) a file silowf did not write: exit 2, the file untouched; silowf's own is replaced."""
    from refusal import assert_refused

    (tmp_path / name).write_text("the user's own data\n")
    assert_refused(["fields", real_fields, "-o", tmp_path / "mine.h5", "--format", "netcdf"],
                   "is not a fields file silowf wrote", capsys, watch=[tmp_path])


@pytest.mark.slow
def test_fields_replaces_its_own_output(real_fields, tmp_path):
    out = tmp_path / "f.h5"
    args = ["fields", str(real_fields), "-o", str(out), "--times", "0.1999", "--width", "0.0008", "--format",
            "netcdf"]
    assert main(args) == 0
    assert main(args) == 0  # the .h5, .xdmf and .nc of the first call are silowf's
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.h5", "f.nc", "f.xdmf"]
