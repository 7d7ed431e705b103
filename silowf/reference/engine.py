"""Python front end of the reference spherocylinder engine (native core: silowf.reference._refstep)."""

from __future__ import annotations

import math

import numpy as np

from . import _refstep
from .params import ContactModel, RefParams, SiloGeometry, stability_report

__all__ = ["ReferenceEngine", "evaluate_forces", "set_threads", "WALL_NAMES"]

WALL_NAMES = {0: "grain", 1: "cylinder", 2: "plate", 3: "plug"}


def set_threads(n: int) -> None:
    """Number of OpenMP threads used by the native core (results do not depend on it)."""
    _refstep.set_threads(int(n))


def _arr(a, shape_last, n, name):
    if a is None:
        return np.zeros(0)
    a = np.ascontiguousarray(a, dtype=np.float64)
    if a.shape != (n, shape_last):
        raise ValueError(f"{name} must have shape ({n}, {shape_last}), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains non-finite values")
    return a


def _native_params(p: RefParams):
    c = _refstep.ContactParams()
    c.model = ContactModel(p.contact_model)  # ValueError for a revision that is not 2 or 3
    c.kn, c.kt = p.kn, p.kt
    c.gamman_gg, c.gamman_gw = p.gamman_gg, p.gamman_gw
    c.gammat_gg, c.gammat_gw = p.gammat_gg, p.gammat_gw
    c.mu_gg, c.mu_gw = p.mu_gg, p.mu_gw
    c.g, c.dt = p.g, p.dt
    c.skin = 0.2 * p.d if p.skin is None else p.skin
    c.parallel_tol = p.parallel_tol
    return c


def _native_geometry(geo: SiloGeometry, Lmax: float):
    g = _refstep.Geometry()
    g.has_cylinder = bool(geo.cylinder) and math.isfinite(geo.R_silo)
    g.R_silo = geo.R_silo if math.isfinite(geo.R_silo) else 0.0
    g.has_base = bool(geo.base)
    g.R_orifice = float(geo.R_orifice)
    g.plug_closed = bool(geo.plug)
    g.has_removal = bool(geo.removal)
    g.z_remove = -2.0 * Lmax if geo.z_remove is None else float(geo.z_remove)
    return g


class ReferenceEngine:
    """True-spherocylinder DEM (paper section 3 contact model, LIGGGHTS hooke/stiffness conventions;
    the tangential cap of params.contact_model).

    positions (n,3): centres; axes (n,3): unit rod axes (body x); or quaternions (n,4, w x y z).
    velocities, angular_velocities (n,3, space frame), default 0.  diameters/lengths (n,) override
    params.d/params.L per grain (mixtures, spheres: L = d).  geometry: SiloGeometry (default: free space).
    All state accessors return copies (numpy arrays ordered by the surviving grains; `ids` gives the
    original index of each row - removal of discharged grains compacts the arrays).
    dt above the stability limit is refused (ValueError) unless check_dt=False.
    """

    def __init__(
        self,
        params: RefParams,
        positions,
        axes=None,
        velocities=None,
        angular_velocities=None,
        *,
        geometry: SiloGeometry | None = None,
        quaternions=None,
        diameters=None,
        lengths=None,
        check_dt: bool = True,
        threads: int | None = None,
    ):
        self.params = params
        self.geometry = geometry if geometry is not None else SiloGeometry.free_space()
        if threads is not None:
            set_threads(threads)
        x = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 3)
        n = x.shape[0]
        d = np.full(n, params.d) if diameters is None else np.ascontiguousarray(diameters, dtype=np.float64)
        L = np.full(n, params.L) if lengths is None else np.ascontiguousarray(lengths, dtype=np.float64)
        if d.shape != (n,) or L.shape != (n,):
            raise ValueError("diameters and lengths must have shape (n,)")
        if check_dt:
            self.check_dt(params, d, L)
        if axes is None and quaternions is None:
            raise ValueError("give axes or quaternions")
        ax = _arr(axes, 3, n, "axes")
        qu = _arr(quaternions, 4, n, "quaternions")
        if ax.size and not np.allclose(np.linalg.norm(ax, axis=1), 1.0, rtol=0, atol=1e-6):
            raise ValueError("axes must be unit vectors")
        self._e = _refstep.Engine(
            _native_params(params),
            _native_geometry(self.geometry, float(L.max()) if n else params.L),
            _arr(x, 3, n, "positions"),
            ax,
            qu,
            _arr(velocities, 3, n, "velocities"),
            _arr(angular_velocities, 3, n, "angular_velocities"),
            d,
            L,
            float(params.density),
        )

    # ------------------------------------------------------------------ checks
    @staticmethod
    def check_dt(params: RefParams, d=None, L=None) -> None:
        shapes = {(params.d, params.L)} if d is None else set(zip(np.atleast_1d(d).tolist(), np.atleast_1d(L).tolist()))
        for di, Li in shapes:
            rep = stability_report(params.replace(d=di, L=Li))
            if not params.dt < rep["dt_max"]:
                raise ValueError(
                    f"dt = {params.dt:.4g} s is above the stability limit {rep['dt_max']:.4g} s of the explicit "
                    f"integrator (2/omega_max, omega_max = sqrt(k/m_eff) = {rep['omega_max']:.4g} 1/s for the "
                    f"{rep['which']} spring of a tip-to-tip contact of rods d = {di:.4g} m, L = {Li:.4g} m, "
                    f"m_eff = {rep['m_eff_min_' + rep['which']]:.4g} kg); use dt <= {0.1 * rep['dt_max']:.3g} s"
                )

    # ------------------------------------------------------------------ stepping
    def step(self, n: int = 1) -> None:
        self._e.step(int(n))

    @property
    def time(self) -> float:
        return self._e.time

    @property
    def dt(self) -> float:
        return self._e.dt

    @property
    def n(self) -> int:
        return self._e.n

    @property
    def steps_done(self) -> int:
        return self._e.steps_done

    # ------------------------------------------------------------------ plug, discharge, walls
    def remove_plug(self) -> None:
        self._e.set_plug(False)

    def insert_plug(self) -> None:
        self._e.set_plug(True)

    @property
    def plug_closed(self) -> bool:
        return self._e.plug_closed

    @property
    def n_removed(self) -> int:
        return self._e.n_removed

    @property
    def discharged_mass(self) -> float:
        return self._e.removed_mass

    def basal_force(self) -> float:
        """Vertical load of the grains on the base (plate incl. rim + plug), N, positive downward."""
        return self._e.basal_force_plate + self._e.basal_force_plug

    def basal_force_components(self) -> dict:
        return {"plate": self._e.basal_force_plate, "plug": self._e.basal_force_plug}

    # ------------------------------------------------------------------ state (copies)
    @property
    def positions(self) -> np.ndarray:
        return self._e.positions()

    @property
    def velocities(self) -> np.ndarray:
        return self._e.velocities()

    @property
    def axes(self) -> np.ndarray:
        return self._e.axes()

    @property
    def quaternions(self) -> np.ndarray:
        return self._e.quaternions()

    @property
    def angular_velocities(self) -> np.ndarray:
        return self._e.angular_velocities()

    @property
    def angular_momenta(self) -> np.ndarray:
        return self._e.angular_momenta()

    @property
    def ids(self) -> np.ndarray:
        return self._e.ids()

    @property
    def masses(self) -> np.ndarray:
        return self._e.masses()

    @property
    def forces(self) -> np.ndarray:
        """Total force (contacts + gravity) of the last evaluation, (n,3)."""
        return self._e.forces()

    @property
    def torques(self) -> np.ndarray:
        return self._e.torques()

    def set_velocities(self, v) -> None:
        self._e.set_velocities(_arr(v, 3, self.n, "velocities"))

    def set_angular_velocities(self, w) -> None:
        self._e.set_angular_velocities(_arr(w, 3, self.n, "angular_velocities"))

    @property
    def n_contacts(self) -> int:
        return self._e.n_contacts

    def contacts(self) -> dict:
        """Contacts of the last force evaluation: i, j (original ids; j = -1 for walls), wall
        (0 grain, 1 cylinder, 2 plate incl. rim, 3 plug), force on i (N), contact_point, normal
        (from j/wall towards i), overlap."""
        return self._e.contacts()

    # ------------------------------------------------------------------ energy
    def energy(self) -> dict:
        """Kinetic (translational, rotational), gravitational (m g z, base plane as reference) and
        elastic (1/2 kn dn^2 + 1/2 kt |dt|^2 over contacts) energies in J, and their total."""
        kt, kr, pg, el = self._e.energies()
        return {
            "kinetic_translational": kt,
            "kinetic_rotational": kr,
            "gravitational": pg,
            "elastic": el,
            "kinetic": kt + kr,
            "total": kt + kr + pg + el,
        }

    def kinetic_energy(self) -> float:
        kt, kr, _, _ = self._e.energies()
        return kt + kr


def evaluate_forces(
    params: RefParams,
    positions,
    axes,
    velocities=None,
    angular_velocities=None,
    *,
    geometry: SiloGeometry | None = None,
    diameters=None,
    lengths=None,
    include_gravity: bool = False,
):
    """One force evaluation, nothing integrated (the "reference step").

    Returns (force (n,3), torque (n,3), contacts dict) with contact forces only (gravity added if
    include_gravity).  Tangential springs start from zero and take one increment v_t dt (what
    LIGGGHTS does on the first step of a new contact), so with zero velocities Ft = 0.
    """
    eng = ReferenceEngine(
        params,
        positions,
        axes,
        velocities,
        angular_velocities,
        geometry=geometry,
        diameters=diameters,
        lengths=lengths,
        check_dt=False,
    )
    f = eng.forces
    if not include_gravity:
        f[:, 2] += eng.masses * params.g
    return f, eng.torques, eng.contacts()
