"""Container of coarse-grained fields + HDF5/XDMF/xarray output."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .grids import AxisymmetricGrid, CartesianGrid
from .kernels import Kernel

FORMAT = "silowf-fields"
FORMAT_VERSION = 1

# name -> (unit, description)
FIELD_INFO = {
    "density": ("kg m^-3", "mass density rho = sum m_i phi_i"),
    "packing_fraction": ("1", "packing (volume) fraction sum V_i phi_i"),
    "momentum": ("kg m^-2 s^-1", "momentum density P = sum m_i v_i phi_i"),
    "velocity": ("m s^-1", "V = P/rho (0 where rho = 0, see mask)"),
    "orientation": ("1", "O = sum m_i l_i l_i phi_i / sum m_i phi_i"),
    "contact_stress": ("Pa", "sigma_c, compressive-positive, [.., a, b] = sum f_a branch_b psi"),
    "kinetic_stress": ("Pa", "sigma_k = sum m_i v'_i v'_i phi_i, compressive-positive"),
    "contact_pressure": ("Pa", "p_c = tr(sigma_c)/3 (> 0 under compression)"),
    "velocity_gradient": ("s^-1", "L[.., i, j] = d V_i / d x_j"),
    "shear_rate": ("s^-1", "strain-rate tensor D = (L + L^T)/2"),
    "shear_rate_magnitude": ("s^-1", "gamma_dot = sqrt(2 D':D'), D' = deviator of D"),
    "wall_force_density": ("N m^-3", "t = sum f_iw phi(r - c_iw), force on grains from walls"),
    "density_gradient": ("kg m^-4", "grad rho from exact kernel gradients (gradient='analytic')"),
    "momentum_gradient": ("kg m^-3 s^-1", "[.., i, j] = d P_i / d x_j, exact kernel gradients"),
    "mask": ("1", "rho > 0"),
}
FIELD_NAMES = [n for n in FIELD_INFO]


class Fields:
    """Coarse-grained fields on a grid.

    Cartesian grids: arrays (nx, ny, nz[, 3[, 3]]), Cartesian components.
    (r, z) grids: arrays (nr, nz[, 3[, 3]]), cylindrical components ordered (r, theta, z).
    ``kind`` is "instantaneous" (one frame, ``time``) or "time_average" (``time_window`` = (t0, t1),
    ``n_frames``).  Where rho = 0 the ratio fields (velocity, orientation, gradients) are 0 and
    ``mask`` is False; ``masked(name)`` returns a numpy masked array.
    """

    def __init__(self, grid, kernel: Kernel, density, packing_fraction, momentum, velocity,
                 orientation=None, contact_stress=None, kinetic_stress=None, velocity_gradient=None,
                 shear_rate=None, shear_rate_magnitude=None, wall_force_density=None, mask=None,
                 density_gradient=None, momentum_gradient=None, gradient_method="central", time=None, kind="instantaneous", time_window=None,
                 n_frames=1, source=None):
        self.grid = grid
        self.kernel = kernel
        self.density = density
        self.packing_fraction = packing_fraction
        self.momentum = momentum
        self.velocity = velocity
        self.orientation = orientation
        self.contact_stress = contact_stress
        self.kinetic_stress = kinetic_stress
        self.velocity_gradient = velocity_gradient
        self.shear_rate = shear_rate
        self.shear_rate_magnitude = shear_rate_magnitude
        self.wall_force_density = wall_force_density
        self.mask = density > 0 if mask is None else mask
        self.density_gradient = density_gradient
        self.momentum_gradient = momentum_gradient
        self.gradient_method = gradient_method
        self.time = time
        self.kind = kind
        self.time_window = time_window
        self.n_frames = n_frames
        self.source = source

    # ------------------------------------------------------------------------------------------
    @property
    def contact_pressure(self):
        if self.contact_stress is None:
            return None
        return np.trace(self.contact_stress, axis1=-2, axis2=-1) / 3.0

    @property
    def stress(self):
        """Total stress sigma_c + sigma_k (compressive-positive)."""
        return self.contact_stress + self.kinetic_stress

    @property
    def speed(self):
        return np.linalg.norm(self.velocity, axis=-1)

    def masked(self, name: str):
        a = getattr(self, name)
        m = ~self.mask
        m = m.reshape(m.shape + (1,) * (a.ndim - m.ndim))
        return np.ma.masked_array(a, mask=np.broadcast_to(m, a.shape))

    def integrate(self, name_or_array):
        a = getattr(self, name_or_array) if isinstance(name_or_array, str) else name_or_array
        return self.grid.integrate(a)

    def items(self):
        for n in FIELD_NAMES:
            a = getattr(self, n)
            if a is not None:
                yield n, a

    def attrs(self) -> dict:
        a = {"format": FORMAT, "format_version": FORMAT_VERSION, "kind": self.kind,
             "stress_sign": "compressive-positive", "gradient_method": self.gradient_method,
             "n_frames": int(self.n_frames)}
        a.update(self.kernel.attrs())
        a.update(self.grid.attrs())
        if self.time is not None:
            a["time_s"] = float(self.time)
        if self.time_window is not None:
            a["time_window_s"] = np.asarray(self.time_window, dtype=float)
        if self.source:
            for key, val in dict(self.source).items():
                a[f"source_{key}"] = val
        if isinstance(self.grid, AxisymmetricGrid):
            a["components"] = "r,theta,z (cylindrical)"
        else:
            a["components"] = "x,y,z"
        return a

    # ------------------------------------------------------------------------------------------
    def to_hdf5(self, target, name: str | None = None, xdmf: bool = True):
        """Write to an HDF5 file path or an h5py group (``name``: subgroup to create).

        Layout (VTK/XDMF order: first axis slowest, LAST axis = x or r fastest)::

          <group>/grid/x, y, z   or   r, z     node coordinates [m]
          <group>/<field>        (nz, ny, nx, ...) or (nz, nr, ...), components last

        attrs: kernel, width_m, cutoff_m, grid, time_s or time_window_s, kind, source_* ...
        With a file path and ``xdmf`` an XDMF sidecar ``<path>.xdmf`` is written for ParaView.
        """
        import h5py

        if isinstance(target, (str, os.PathLike)):
            path = Path(target)
            with h5py.File(path, "w") as h5:
                grp = h5.create_group(name) if name else h5
                self._write_group(grp)
                h5.attrs["format"] = FORMAT
                h5.attrs["format_version"] = FORMAT_VERSION
            if xdmf:
                write_xdmf(path, [(name or "", self)])
            return path
        grp = target.create_group(name) if name else target
        self._write_group(grp)
        return grp

    def _write_group(self, grp):
        for k, v in self.attrs().items():
            grp.attrs[k] = v
        gg = grp.require_group("grid")
        if isinstance(self.grid, CartesianGrid):
            for axn, c in zip("xyz", self.grid.coords):
                d = gg.create_dataset(axn, data=c)
                d.attrs["unit"] = "m"
        else:
            for axn, c in zip("rz", self.grid.coords):
                d = gg.create_dataset(axn, data=c)
                d.attrs["unit"] = "m"
        nsp = len(self.grid.shape)
        for n, a in self.items():
            a = np.asarray(a)
            if a.dtype == bool:
                a = a.astype(np.uint8)
            perm = tuple(reversed(range(nsp))) + tuple(range(nsp, a.ndim))
            d = grp.create_dataset(n, data=np.ascontiguousarray(np.transpose(a, perm)), compression="gzip",
                                   compression_opts=4, shuffle=True)  # every HDF5 tool decodes gzip
            d.attrs["unit"], d.attrs["description"] = FIELD_INFO[n]
            d.attrs["axes"] = ("z,y,x" if nsp == 3 else "z,r") + ("" if a.ndim == nsp else ",components")

    @classmethod
    def from_hdf5(cls, group) -> "Fields":
        """Read back a group written by ``to_hdf5`` (h5py group or file path)."""
        import h5py

        if isinstance(group, (str, os.PathLike)):
            with h5py.File(group, "r") as h5:
                return cls.from_hdf5(h5)
        at = dict(group.attrs)
        kernel = Kernel(str(at["kernel"]), float(at["width_m"]), float(at["cutoff_ratio"]))
        if str(at["grid"]) == "rz":
            grid = AxisymmetricGrid(float(at["r_max_m"]), float(at["z_lower_m"]), float(at["z_upper_m"]),
                                    tuple(int(s) for s in at["shape"]))
        else:
            grid = CartesianGrid(at["lower_m"], at["upper_m"], tuple(int(s) for s in at["shape"]),
                                 tuple(bool(p) for p in at["periodic"]))
        nsp = len(grid.shape)
        data = {}
        for n in FIELD_NAMES:
            if n in group and n != "contact_pressure":
                a = group[n][()]
                perm = tuple(reversed(range(nsp))) + tuple(range(nsp, a.ndim))
                data[n] = np.transpose(a, perm)
        mask = data.pop("mask", None)
        f = cls(grid=grid, kernel=kernel, mask=None if mask is None else mask.astype(bool),
                gradient_method=str(at.get("gradient_method", "central")), kind=str(at.get("kind", "")),
                time=float(at["time_s"]) if "time_s" in at else None,
                time_window=tuple(at["time_window_s"]) if "time_window_s" in at else None,
                n_frames=int(at.get("n_frames", 1)), **data)
        return f

    def to_xarray(self):
        """xarray.Dataset of the fields (xarray is optional: raises ImportError if missing)."""
        try:
            import xarray as xr
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError("Fields.to_xarray needs xarray, which is not a silowf dependency: "
                              "pip install xarray") from exc
        if isinstance(self.grid, CartesianGrid):
            dims = ("x", "y", "z")
            comp = ("x", "y", "z")
        else:
            dims = ("r", "z")
            comp = ("r", "theta", "z")
        coords = dict(zip(dims, self.grid.coords))
        coords["i"] = list(comp)
        coords["j"] = list(comp)
        data = {}
        for n, a in self.items():
            extra = a.ndim - len(dims)
            data[n] = (dims + ("i", "j")[:extra], a, {"units": FIELD_INFO[n][0],
                                                      "description": FIELD_INFO[n][1]})
        if self.contact_stress is not None:
            data["contact_pressure"] = (dims, self.contact_pressure, {"units": "Pa"})
        return xr.Dataset(data, coords=coords, attrs={k: (v.tolist() if isinstance(v, np.ndarray) else v)
                                                       for k, v in self.attrs().items()})

    def plot(self, name="packing_fraction", ax=None, component=None, mirror=True, **kw):
        """Quick colour map: (r, z) grids are drawn mirrored about the axis (like the paper's fig. 7);
        Cartesian grids show the y = middle slice."""
        from .plot import plot_field

        return plot_field(self, name, ax=ax, component=component, mirror=mirror, **kw)

    def __repr__(self):
        return f"Fields({self.kind}, grid={self.grid!r}, kernel={self.kernel!r}, time={self.time})"


def _xdmf_grid(name: str, f: Fields, h5name: str, prefix: str) -> str:
    g = f.grid
    lines = []
    p = f"{h5name}:{prefix}"
    if isinstance(g, CartesianGrid):
        nx, ny, nz = g.shape
        lines.append(f'    <Grid Name="{name or "fields"}" GridType="Uniform">')
        if f.time is not None:
            lines.append(f'      <Time Value="{f.time:.9g}"/>')
        lines.append(f'      <Topology TopologyType="3DRectMesh" Dimensions="{nz} {ny} {nx}"/>')
        lines.append('      <Geometry GeometryType="VXVYVZ">')
        for axn, n in zip("xyz", (nx, ny, nz)):
            lines.append(f'        <DataItem Dimensions="{n}" NumberType="Float" Precision="8" '
                         f'Format="HDF">{p}/grid/{axn}</DataItem>')
        dims = f"{nz} {ny} {nx}"
    else:
        nr, nzz = g.shape
        lines.append(f'    <Grid Name="{name or "fields"}" GridType="Uniform">')
        if f.time is not None:
            lines.append(f'      <Time Value="{f.time:.9g}"/>')
        lines.append(f'      <Topology TopologyType="2DRectMesh" Dimensions="{nzz} {nr}"/>')
        lines.append('      <Geometry GeometryType="VXVY">')
        lines.append(f'        <DataItem Dimensions="{nr}" NumberType="Float" Precision="8" '
                     f'Format="HDF">{p}/grid/r</DataItem>')
        lines.append(f'        <DataItem Dimensions="{nzz}" NumberType="Float" Precision="8" '
                     f'Format="HDF">{p}/grid/z</DataItem>')
        dims = f"{nzz} {nr}"
    lines.append("      </Geometry>")
    nsp = len(g.shape)
    for n, a in f.items():
        extra = a.shape[nsp:]
        if n == "mask":
            typ, prec, nt = "Scalar", 1, "UChar"
        else:
            typ, prec, nt = "Scalar", 8, "Float"
        if extra == (3,):
            typ = "Vector"
        elif extra == (3, 3):
            typ = "Tensor"
        ed = " ".join(str(e) for e in extra)
        lines.append(f'      <Attribute Name="{n}" AttributeType="{typ}" Center="Node">')
        lines.append(f'        <DataItem Dimensions="{dims}{(" " + ed) if ed else ""}" NumberType="{nt}" '
                     f'Precision="{prec}" Format="HDF">{p}/{n}</DataItem>')
        lines.append("      </Attribute>")
    lines.append("    </Grid>")
    return "\n".join(lines)


def write_xdmf(h5path, entries) -> Path:
    """XDMF sidecar ``<h5path minus .h5>.xdmf`` for [(group_name, Fields), ...] stored in h5path."""
    h5path = Path(h5path)
    out = h5path.with_suffix(".xdmf")
    body = []
    for name, f in entries:
        prefix = "/" + name.strip("/") if name else ""
        body.append(_xdmf_grid(name.strip("/").replace("/", "_"), f, h5path.name, prefix))
    txt = ['<?xml version="1.0" ?>', '<Xdmf Version="3.0">', "  <Domain>",
           '   <Grid Name="fields" GridType="Collection" CollectionType="Temporal">' if len(entries) > 1 else "",
           *body, "   </Grid>" if len(entries) > 1 else "", "  </Domain>", "</Xdmf>", ""]
    out.write_text("\n".join(t for t in txt if t != ""))
    return out
