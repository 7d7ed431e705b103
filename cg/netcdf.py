"""fields.h5 -> CF-1.8 netCDF-4 (``fields.nc``) that ``xarray.open_dataset`` and netCDF tools open.

This module owns the netCDF names, units and long names.  Layout (one file per run, the HDF5
snapshots stacked along ``time`` in time order):

  dims     time, z, r                      (r, z) grids
           time, z, y, x                   Cartesian grids
           component                       vector components: ("r", "z") in-plane on (r, z) grids,
                                           ("x", "y", "z") on Cartesian grids
           component_i, component_j        tensor components (r, theta, z) or (x, y, z)
           nv                              2, bounds of ``time``
  coords   time [s] (time averages: mid-window; ``time_bnds`` = window, instants: [t, t]),
           r, z or x, y, z [m] (node coordinates), component, component_i, component_j (labels)
  vars     every field of fields.h5 under the same name, dims (time, z, r[, component]) etc.;
           on (r, z) grids a vector ``X`` holds (X_r, X_z) and its azimuthal component is the
           separate variable ``X_theta`` (time, z, r); ``mask`` is int8 (1: rho > 0)
           snapshot (time): the fields.h5 snapshot name; n_frames (time)
           cell_volume (z, r) or (z, y, x) [m^3]: CF cell measure (quadrature weights), so that
           ``(ds.density * ds.cell_volume).sum(("z", "r"))`` is the grains' mass

Values are the HDF5 arrays unchanged (float64), stored with shuffle + deflate level 4.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .fields import FIELD_INFO
from .grids import AxisymmetricGrid, CartesianGrid

CONVENTIONS = "CF-1.8"
#: the global ``source`` attribute of every netCDF file silowf writes (how ``silowf fields`` recognises its own)
SOURCE = "silowf fields"

# netCDF variable name -> long_name (units: FIELD_INFO, SI in UDUNITS syntax)
LONG_NAMES = {
    "density": "coarse-grained mass density",
    "packing_fraction": "coarse-grained packing (solid volume) fraction",
    "momentum": "coarse-grained momentum density",
    "velocity": "coarse-grained velocity (momentum density / mass density)",
    "orientation": "mass-weighted orientation tensor of the grain axes",
    "contact_stress": "contact stress, compressive-positive",
    "kinetic_stress": "kinetic (streaming) stress, compressive-positive",
    "contact_pressure": "contact pressure tr(contact_stress)/3",
    "velocity_gradient": "velocity gradient dV_i/dx_j",
    "shear_rate": "strain-rate tensor (L + L^T)/2",
    "shear_rate_magnitude": "shear-rate magnitude sqrt(2 D':D')",
    "wall_force_density": "force density on grains from the walls",
    "density_gradient": "gradient of the mass density",
    "momentum_gradient": "momentum density gradient dP_i/dx_j",
    "mask": "mass density > 0",
}
VECTOR_THETA_SUFFIX = "_theta"
COORD_INFO = {
    "time": ("s", "simulated time (time averages: middle of the window)"),
    "r": ("m", "distance from the silo axis"),
    "x": ("m", "x coordinate"),
    "y": ("m", "y coordinate"),
    "z": ("m", "height (z coordinate)"),
}
ENCODING = {"zlib": True, "complevel": 4, "shuffle": True}


def _snapshot_arrays(grp):
    """{name: array in HDF5 layout (nz, nr, ...) or (nz, ny, nx, ...)} of one fields.h5 snapshot."""
    return {n: grp[n][()] for n in FIELD_INFO if n in grp}


def to_dataset(h5path: str | os.PathLike):
    """xarray.Dataset (CF-1.8 layout above) of every snapshot of a ``silowf fields`` HDF5 file."""
    import h5py
    import xarray as xr

    h5path = Path(h5path)
    with h5py.File(h5path, "r") as h5:
        names = [str(s) for s in h5.attrs["snapshots"]] if "snapshots" in h5.attrs else []
        groups = [h5[f"snapshots/{n}"] for n in names] if names else [h5]
        if not names:
            names = [str(h5.attrs.get("kind", "fields"))]
        g0 = groups[0]
        rz = str(g0.attrs["grid"]) == "rz"
        sp = ("z", "r") if rz else ("z", "y", "x")
        coords = {a: g0[f"grid/{a}"][()] for a in sp}
        times, bnds, nfr = [], [], []
        per = []
        for g in groups:
            if "time_window_s" in g.attrs:
                t0, t1 = (float(v) for v in g.attrs["time_window_s"])
            else:
                t0 = t1 = float(g.attrs.get("time_s", np.nan))
            times.append(0.5 * (t0 + t1))
            bnds.append((t0, t1))
            nfr.append(int(g.attrs.get("n_frames", 1)))
            arr = _snapshot_arrays(g)
            if set(arr) != set(_snapshot_arrays(g0)) or any(arr[n].shape != v.shape for n, v in
                                                              _snapshot_arrays(g0).items()):
                raise ValueError(f"{h5path}: snapshots differ in fields or grid; cannot stack along time")
            per.append(arr)
        attrs0 = dict(g0.attrs)
        file_attrs = dict(h5.attrs)
    comp3 = ["r", "theta", "z"] if rz else ["x", "y", "z"]
    data = {}
    for n in per[0]:
        a = np.stack([p[n] for p in per])
        unit = FIELD_INFO[n][0]
        at = {"units": unit, "long_name": LONG_NAMES[n], "description": FIELD_INFO[n][1]}
        extra = a.ndim - 1 - len(sp)
        if n == "mask":
            data[n] = (("time",) + sp, a.astype(np.int8), {"long_name": LONG_NAMES[n], "units": "1",
                                                           "flag_values": np.array([0, 1], np.int8),
                                                           "flag_meanings": "empty occupied"})
        elif extra == 0:
            data[n] = (("time",) + sp, a, at)
        elif extra == 1:
            if rz:
                data[n] = (("time",) + sp + ("component",), a[..., [0, 2]], dict(at, long_name=at["long_name"]
                                                                               + ", in-plane (r, z) components"))
                data[n + VECTOR_THETA_SUFFIX] = (("time",) + sp, a[..., 1],
                                                 dict(at, long_name=at["long_name"] + ", azimuthal component"))
            else:
                data[n] = (("time",) + sp + ("component",), a, at)
        else:
            data[n] = (("time",) + sp + ("component_i", "component_j"), a, at)
    # CF cell measure: the grid's quadrature weights, so that (f * cell_volume).sum() = grid.integrate(f)
    # ((r, z): 2 pi r dr dz plus the axis corrections of AxisymmetricGrid on the first four radial cells)
    if rz:
        grid = AxisymmetricGrid(float(attrs0["r_max_m"]), float(attrs0["z_lower_m"]), float(attrs0["z_upper_m"]),
                                tuple(int(v) for v in attrs0["shape"]))
    else:
        grid = CartesianGrid(attrs0["lower_m"], attrs0["upper_m"], tuple(int(v) for v in attrs0["shape"]),
                             tuple(bool(p) for p in attrs0["periodic"]))
    cv = np.transpose(grid.weights(), tuple(reversed(range(len(sp)))))
    data["cell_volume"] = (sp, cv, {"units": "m^3", "long_name": "volume of the grid cell (quadrature weight; "
                                    "(r, z): of the ring around the axis)"})
    for n in list(data):
        if n != "cell_volume" and data[n][0][:1] == ("time",) and data[n][0][1:1 + len(sp)] == sp:
            data[n][2]["cell_measures"] = "volume: cell_volume"
    data["time_bnds"] = (("time", "nv"), np.asarray(bnds, float), {"units": "s"})
    data["snapshot"] = (("time",), np.asarray(names, dtype=object), {"long_name": "fields.h5 snapshot name"})
    data["n_frames"] = (("time",), np.asarray(nfr, np.int32), {"long_name": "frames averaged", "units": "1"})
    cds = {"time": ("time", np.asarray(times, float))}
    for a in sp:
        cds[a] = (a, coords[a])
    cds["component"] = ("component", ["r", "z"] if rz else ["x", "y", "z"])
    cds["component_i"] = ("component_i", comp3)
    cds["component_j"] = ("component_j", comp3)
    ds = xr.Dataset(data, coords=cds)
    for a, (u, ln) in COORD_INFO.items():
        if a in ds.coords:
            ds[a].attrs.update(units=u, long_name=ln)
    ds["time"].attrs.update(standard_name="time", axis="T", bounds="time_bnds")
    ds["z"].attrs.update(axis="Z", positive="up")
    if rz:
        ds["r"].attrs["axis"] = "X"
    else:
        ds["x"].attrs["axis"] = "X"
        ds["y"].attrs["axis"] = "Y"
    for c in ("component", "component_i", "component_j"):
        ds[c].attrs["long_name"] = ("vector" if c == "component" else "tensor") + " component"
    ga = {"Conventions": CONVENTIONS, "title": "silowf coarse-grained fields",
          "source": SOURCE, "history": f"converted from {h5path.name}",
          "components": "r,theta,z (cylindrical); vectors: (r, z) in 'component' + <name>_theta"
          if rz else "x,y,z"}
    for k in ("grid", "kernel", "width_m", "cutoff_m", "cutoff_ratio", "stress_sign", "gradient_method",
              "r_max_m", "z_lower_m", "z_upper_m", "lower_m", "upper_m", "node_placement"):
        if k in attrs0:
            ga[k] = _attr(attrs0[k])
    for k in ("source_run_hash", "grain_shape", "grain_length_m", "width_rule"):
        if k in file_attrs:
            ga[k] = _attr(file_attrs[k])
    ds.attrs.update(ga)
    return ds


def _attr(v):
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.ndarray) and v.dtype.kind == "b":
        return v.astype(np.int8)
    if isinstance(v, (np.bool_, bool)):
        return int(v)
    return v


def write_netcdf(h5path: str | os.PathLike, out: str | os.PathLike | None = None) -> Path:
    """Write the CF-1.8 netCDF-4 file of a fields HDF5 file (default: beside it, suffix .nc)."""
    h5path = Path(h5path)
    out = Path(out) if out is not None else h5path.with_suffix(".nc")
    if out.resolve() == h5path.resolve():
        raise ValueError(f"{out}: the netCDF file would replace the fields HDF5 file")
    ds = to_dataset(h5path)
    enc = {n: dict(ENCODING) for n, v in ds.data_vars.items() if v.dtype.kind in "fiu"}
    tmp = out.with_name(out.name + ".tmp")
    try:
        ds.to_netcdf(tmp, engine=_engine(), encoding=enc)
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return out


def _engine() -> str:
    try:
        import netCDF4  # noqa: F401

        return "netcdf4"
    except ImportError:
        return "h5netcdf"
