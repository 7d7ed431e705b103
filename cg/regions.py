"""Region averages (the paper's orifice region) and time averages of fields."""
from __future__ import annotations

import numpy as np

from .fields import Fields
from .grids import AxisymmetricGrid, CartesianGrid


def _overlap(lo, hi, a, b):
    return np.clip(np.minimum(hi, b) - np.maximum(lo, a), 0.0, None)


def _region_weights(grid, radius, z0, z1):
    """Volume of each cell inside the cylinder r < radius, z0 < z < z1 (exact for (r, z) cells; cell
    centres inside for Cartesian grids)."""
    if isinstance(grid, AxisymmetricGrid):
        r = grid.r
        rlo, rhi = r - grid.dr / 2, r + grid.dr / 2
        rr = np.clip(rhi, None, radius)
        area = np.pi * np.clip(rr ** 2 - rlo ** 2, 0.0, None)
        zl = grid.z - grid.dz / 2
        fz = _overlap(zl, zl + grid.dz, z0, z1)
        return area[:, None] * fz[None, :]
    x, y, z = np.meshgrid(*grid.coords, indexing="ij")
    inside = (x ** 2 + y ** 2 < radius ** 2) & (z > z0) & (z < z1)
    return inside * grid.cell_volume


def region_average_cylinder(fields: Fields, radius: float, z0: float, z1: float) -> dict:
    """Averages over the cylinder r < radius, z0 < z < z1 around the z axis:
    phi = int phi dV / V_region (volume average), vz = int P_z dV / int rho dV (mass-weighted, i.e. the
    mean axial velocity of the mass in the region), Ozz = int rho O_zz dV / int rho dV (mass-weighted, as
    in the definition of O).  The region volume is integrated cell by cell (exact annulus/slab overlaps on
    (r, z) grids; cell centres inside the cylinder on Cartesian grids)."""
    w = _region_weights(fields.grid, radius, z0, z1)
    vol = w.sum()
    if vol <= 0:
        raise ValueError("the region contains no grid cell")
    mass = (w * fields.density).sum()
    phi = (w * fields.packing_fraction).sum() / vol
    vz = (w * fields.momentum[..., 2]).sum() / mass if mass > 0 else np.nan
    ozz = np.nan
    if fields.orientation is not None and mass > 0:
        ozz = (w * fields.density * fields.orientation[..., 2, 2]).sum() / mass
    return {"phi": float(phi), "vz": float(vz), "Ozz": float(ozz), "mass_kg": float(mass),
            "volume_m3": float(vol)}


def orifice_region_average(data, orifice_diameter: float, height: float, z_orifice: float = 0.0,
                           kernel=None, spacing=None, **particles) -> dict:
    """The paper's orifice region (fig. 6): cylinder of the orifice diameter, height ``height`` (the paper:
    L/2) on the orifice plane z_orifice, centred on the silo axis.

    ``data`` is either a Fields object (any grid) or positions (N, 3); with positions pass
    ``velocities, masses, volumes[, orientations]`` as keywords and a ``kernel``: a local (r, z) grid
    (spacing default w/4) covering the region is coarse-grained first.
    Returns dict(phi, vz, Ozz, mass_kg, volume_m3); see region_average_cylinder for the definitions."""
    R = 0.5 * float(orifice_diameter)
    z0, z1 = float(z_orifice), float(z_orifice) + float(height)
    if isinstance(data, Fields):
        return region_average_cylinder(data, R, z0, z1)
    from .compute import CoarseGraining

    if kernel is None:
        raise ValueError("pass kernel= when averaging particle data")
    h = spacing or kernel.width / 4
    nr = max(1, int(np.ceil(R / h)))
    nz = max(1, int(np.ceil((z1 - z0) / h)))
    grid = AxisymmetricGrid(R, z0, z1, (nr, nz))
    pos = np.asarray(data, float)
    f = CoarseGraining(grid, kernel).compute(pos, particles["velocities"], particles["masses"],
                                             particles["volumes"], particles.get("orientations"))
    return region_average_cylinder(f, R, z0, z1)


def time_average(fields_list) -> Fields:
    """Average of several frames on the same grid/kernel (labelled kind="time_average").
    Additive fields (rho, phi, P, sigma_c, sigma_k, t) are averaged; V = <P>/<rho> and
    O = <rho O>/<rho> (Favre, mass-weighted); the kinetic stress is the average of the per-frame
    fluctuation stresses (it does not include the fluctuation of V between frames); shear rate from
    central differences of the averaged V."""
    fl = list(fields_list)
    if not fl:
        raise ValueError("no frames to average")
    g, k = fl[0].grid, fl[0].kernel
    n = len(fl)

    def mean(name):
        arrs = [getattr(f, name) for f in fl]
        if any(a is None for a in arrs):
            return None
        return sum(arrs) / n

    rho = mean("density")
    P = mean("momentum")
    mask = rho > 0
    V = np.zeros_like(P)
    V[mask] = P[mask] / rho[mask, None]
    O = None
    if all(f.orientation is not None for f in fl):
        On = sum(f.density[..., None, None] * f.orientation for f in fl) / n
        O = np.zeros_like(On)
        O[mask] = On[mask] / rho[mask, None, None]
    from .compute import _cart_velocity_gradient, _cyl_velocity_gradient, _sym_dev_magnitude

    if isinstance(g, CartesianGrid):
        L = _cart_velocity_gradient(P, rho, V, g)
    else:
        L = _cyl_velocity_gradient(P, rho, V, g)
    D = 0.5 * (L + np.swapaxes(L, -1, -2))
    gam = _sym_dev_magnitude(D)
    gam[~mask] = 0.0
    times = [f.time for f in fl if f.time is not None]
    window = (min(times), max(times)) if times else None
    return Fields(grid=g, kernel=k, density=rho, packing_fraction=mean("packing_fraction"), momentum=P,
                  velocity=V, orientation=O, contact_stress=mean("contact_stress"),
                  kinetic_stress=mean("kinetic_stress"), velocity_gradient=L, shear_rate=D,
                  shear_rate_magnitude=gam, wall_force_density=mean("wall_force_density"), mask=mask,
                  kind="time_average", time_window=window, n_frames=n, source=fl[0].source,
                  time=None)
