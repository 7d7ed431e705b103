"""Compute objects: particles (+ contacts) -> coarse-grained fields on a grid."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _core
from .fields import Fields
from .grids import AxisymmetricGrid, CartesianGrid
from .kernels import Kernel


@dataclass
class Contacts:
    """Contact list, one row per contact (each pair once).

    i, j
        Grain indices (rows of the particle arrays); ``force`` is the force ON i FROM j [N].
    contact_point
        Optional contact points c [m].  Given, the stress path is r_i -> c -> r_j (two straight
        segments, each with the exact line integral); absent, the straight branch r_i -> r_j.
        For spheres the two coincide (c lies on the branch).
    """

    i: np.ndarray
    j: np.ndarray
    force: np.ndarray
    contact_point: np.ndarray | None = None

    def __post_init__(self):
        self.i = np.asarray(self.i, dtype=np.int64).reshape(-1)
        self.j = np.asarray(self.j, dtype=np.int64).reshape(-1)
        self.force = np.asarray(self.force, dtype=float).reshape(-1, 3)
        if self.contact_point is not None:
            self.contact_point = np.asarray(self.contact_point, dtype=float).reshape(-1, 3)
        n = len(self.i)
        if len(self.j) != n or len(self.force) != n or (
                self.contact_point is not None and len(self.contact_point) != n):
            raise ValueError("contact arrays must have the same length")

    def __len__(self):
        return len(self.i)


@dataclass
class WallContacts:
    """Grain-boundary contacts: ``force`` on grain i FROM the wall [N] acting at ``contact_point`` [m].
    The stress path runs from the grain centre to the contact point (Weinhart et al. 2012); the force
    also enters the wall force density t(r) = sum f_iw phi(r - c_iw)."""

    i: np.ndarray
    force: np.ndarray
    contact_point: np.ndarray

    def __post_init__(self):
        self.i = np.asarray(self.i, dtype=np.int64).reshape(-1)
        self.force = np.asarray(self.force, dtype=float).reshape(-1, 3)
        self.contact_point = np.asarray(self.contact_point, dtype=float).reshape(-1, 3)
        if not (len(self.i) == len(self.force) == len(self.contact_point)):
            raise ValueError("wall contact arrays must have the same length")

    def __len__(self):
        return len(self.i)


def _as2d(a, n, name):
    a = np.ascontiguousarray(np.asarray(a, dtype=float))
    if a.shape != (n, 3):
        raise ValueError(f"{name} must have shape ({n}, 3), got {a.shape}")
    return a


def _as1d(a, n, name):
    a = np.asarray(a, dtype=float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    a = np.ascontiguousarray(a.reshape(-1))
    if a.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {a.shape}")
    return a


def _sym_dev_magnitude(D):
    tr = np.trace(D, axis1=-2, axis2=-1)
    Dd = D - tr[..., None, None] / 3 * np.eye(3)
    return np.sqrt(2.0 * np.einsum("...ij,...ij->...", Dd, Dd))


class CoarseGraining:
    """Coarse-graining compute object (freud style): ``CoarseGraining(grid, kernel).compute(...)``.

    Sign convention: stresses are COMPRESSIVE-POSITIVE::

        sigma_c = sum_contacts f_ij (x) (r_i - r_j) psi_ij   (+ walls: f_iw (x) (r_i - c_iw) psi),
        sigma_k = + sum_i m_i v'_i (x) v'_i phi_i,  v'_i = v_i - V(r),

    so the contact pressure p_c = tr(sigma_c)/3 is positive in a compressed packing and the momentum
    balance reads d(P)/dt + div(rho V V) = -div(sigma_c + sigma_k) + rho g + t, with the wall force density
    t(r) = sum f_iw phi(r - c_iw) (force on the grains from the walls).  (Tensile-positive Cauchy stress is
    -sigma.)  Tensor index order: sigma[..., a, b] = sum f_a branch_b psi.

    Parameters
    ----------
    grid : CartesianGrid or AxisymmetricGrid
    kernel : Kernel
    nthreads : OpenMP threads (0: OMP default).  Results are deterministic for a fixed thread count.
    gradient : "central" (second-order central differences of V on the grid, the paper's choice) or
        "analytic" (Cartesian grids only: grad V = (grad P - V grad rho)/rho with exact kernel gradients).
    ntheta : Gauss-Legendre points of the azimuthal integral on (r, z) grids.
    segment_points_per_width : (r, z) grids only: Gauss-Legendre points per kernel width along each
        contact segment (the line integral of the exact azimuthally averaged kernel; space integrals of
        sigma_c are exact for any number of points).
    ntheta_contacts : azimuthal Gauss-Legendre points for the contact segments on (r, z) grids (default 12:
        ~1e-9 of the maximum, far below the ~1e-3 error of the quadrature along the segments).
    contact_path : "segments" (default: the exact line integral along r_i -> [c ->] r_j; on (r, z) grids
        by Gauss-Legendre along the segment) or "grain" (fast approximation: each grain's share
        f (x) (r_i - c) is deposited with the point kernel at the grain centre, the shares summed per grain
        and deposited in the same pass as the particle fields; space integrals unchanged,
        pointwise it is the classical Love-Weber smearing and does NOT satisfy the divergence identity).
    rz_contact_method : (r, z) grids, contact_path="segments": "quadrature" (default: the truncated kernel,
        Gauss-Legendre along the segment x Gauss-Legendre in theta per node, ~1e-3 pointwise) or "ring"
        (Gaussian kernels only, ~1.4x faster on the contact part of the benchmark silo frame (cg_speed.py):
        the azimuthal average of the UNTRUNCATED Gaussian in closed form,
        N e^{-((r - r_s)^2 + (z - z_s)^2)/2w^2} I0e(r r_s/w^2) and its cos / sin^2 moments, which factorises
        into per-row x per-column factors; Gauss-Legendre along the segment with ring_points_per_width
        points per width (+2); window +- ring_window widths.  Space integrals exact (< 1e-7); pointwise
        within ~1e-7 of the max of the exact line integral of the untruncated Gaussian, which differs from
        the truncated kernel by its normalisation (1.1e-3 at c = 4) and the tail beyond r_c).
    """

    def __init__(self, grid, kernel: Kernel, nthreads: int = 0, gradient: str = "central",
                 ntheta: int = 16, segment_points_per_width: float = 1.5, ntheta_contacts: int = 12,
                 contact_path: str = "segments", rz_contact_method: str = "quadrature",
                 ring_points_per_width: float = 2.0, ring_window: float = 6.0):
        if not isinstance(grid, (CartesianGrid, AxisymmetricGrid)):
            raise TypeError("grid must be a CartesianGrid or an AxisymmetricGrid")
        if gradient not in ("central", "analytic"):
            raise ValueError("gradient must be 'central' or 'analytic'")
        if gradient == "analytic" and isinstance(grid, AxisymmetricGrid):
            raise ValueError("analytic gradients are implemented for Cartesian grids only")
        self.grid = grid
        self.kernel = kernel
        self.nthreads = int(nthreads)
        self.gradient = gradient
        self.ntheta = int(ntheta)
        self.segment_points_per_width = float(segment_points_per_width)
        self.ntheta_contacts = int(ntheta_contacts)
        if contact_path not in ("segments", "grain"):
            raise ValueError("contact_path must be 'segments' or 'grain'")
        self.contact_path = contact_path
        if rz_contact_method not in ("quadrature", "ring"):
            raise ValueError("rz_contact_method must be 'quadrature' or 'ring'")
        if rz_contact_method == "ring" and kernel.name != "gaussian":
            raise ValueError("rz_contact_method='ring' needs the 'gaussian' kernel")
        self.rz_contact_method = rz_contact_method
        self.ring_points_per_width = float(ring_points_per_width)
        self.ring_window = float(ring_window)

    # ------------------------------------------------------------------------------------------
    def compute(self, positions, velocities, masses, volumes, orientations=None, contacts=None,
                wall_contacts=None, time=None, source=None) -> Fields:
        """Coarse-grain one frame.

        positions (N, 3) [m] (NaN rows are ignored), velocities (N, 3) [m/s], masses (N,) [kg],
        volumes (N,) [m^3], orientations (N, 3) unit long axes (rods; None for spheres),
        contacts : Contacts (grain-grain, force on i from j), wall_contacts : WallContacts.
        """
        pos = np.ascontiguousarray(np.asarray(positions, dtype=float))
        if pos.ndim != 2 or pos.shape[1] != 3:
            raise ValueError("positions must be (N, 3)")
        n = len(pos)
        vel = _as2d(velocities, n, "velocities")
        m = _as1d(masses, n, "masses")
        vol = _as1d(volumes, n, "volumes")
        ori = None
        if orientations is not None:
            ori = _as2d(orientations, n, "orientations")
            norm = np.linalg.norm(ori, axis=1)
            ok = norm > 0
            ori = ori.copy()
            ori[ok] /= norm[ok, None]
        # absent grains (NaN positions) must not leak NaN velocities into the sums
        valid = np.all(np.isfinite(pos), axis=1)
        if not np.all(valid):
            vel = np.where(valid[:, None], vel, 0.0)
            if ori is not None:
                ori = np.where(valid[:, None], ori, 0.0)
        if isinstance(self.grid, CartesianGrid):
            f = self._compute_cart(pos, vel, m, vol, ori, contacts, wall_contacts)
        else:
            f = self._compute_rz(pos, vel, m, vol, ori, contacts, wall_contacts)
        f.time = time
        f.source = source
        return f

    # ------------------------------------------------------------------------------------------
    def _contact_points(self, pos, contacts):
        """(r_i, r_j, c) of the contacts, r_j and c as the minimum images nearest r_i on periodic axes (c None
        without contact points)."""
        ri = pos[contacts.i]
        rj = pos[contacts.j]
        cp = contacts.contact_point
        if isinstance(self.grid, CartesianGrid) and any(self.grid.periodic):
            L = self.grid.box
            per = np.asarray(self.grid.periodic)

            def image(x):
                d = x - ri
                d[:, per] -= L[per] * np.round(d[:, per] / L[per])
                return ri + d

            rj = image(rj)
            cp = None if cp is None else image(cp)
        return ri, rj, cp

    def _segments(self, pos, contacts, wall_contacts, split=False):
        """The contact paths as segments a -> b with their tensors T = f (x) (a - b): r_i -> c -> r_j (contacts
        with points), r_i -> r_j (without), r_i -> c_iw (walls), and the grain at whose centre each one's share
        goes on contact_path="grain" (i, j, i).  split: a straight branch r_i -> r_j as two halves (T/2 on i and
        on j), else once (owner i).  Segments with non-finite ends or tensors are left out.  (a, b, T, owner),
        or None without contacts."""
        A, B, F, O = [], [], [], []
        if contacts is not None and len(contacts):
            ri, rj, cp = self._contact_points(pos, contacts)
            f, i, j = contacts.force, contacts.i, contacts.j
            if cp is None and split:
                parts = [(ri, rj, 0.5 * f, i), (ri, rj, 0.5 * f, j)]
            elif cp is None:
                parts = [(ri, rj, f, i)]
            else:
                parts = [(ri, cp, f, i), (cp, rj, f, j)]
            for x in parts:
                A.append(x[0]), B.append(x[1]), F.append(x[2]), O.append(x[3])
        if wall_contacts is not None and len(wall_contacts):
            A.append(pos[wall_contacts.i]), B.append(wall_contacts.contact_point), F.append(wall_contacts.force)
            O.append(wall_contacts.i)
        if not A:
            return None
        a, b, f, owner = (np.concatenate(x) for x in (A, B, F, O))
        T = (f[:, :, None] * (a - b)[:, None, :]).reshape(-1, 9)
        keep = np.isfinite(T).all(axis=1)  # (a non-finite end makes a column of T non-finite)
        if not keep.all():
            a, b, T, owner = a[keep], b[keep], T[keep], owner[keep]
        return np.ascontiguousarray(a), np.ascontiguousarray(b), np.ascontiguousarray(T), owner

    def _grain_tensors(self, pos, contacts, wall_contacts):
        """contact_path="grain": per grain the sum of its segments' shares (N, 9), deposited with the point
        kernel at the grain centre in the same pass as the particle fields (Love-Weber smearing); None without
        contacts."""
        seg = self._segments(pos, contacts, wall_contacts, split=True)
        if seg is None:
            return None
        _, _, T, owner = seg
        return np.stack([np.bincount(owner, weights=t, minlength=len(pos)) for t in np.ascontiguousarray(T.T)],
                        axis=1)

    # ------------------------------------------------------------------------------------------
    def _compute_cart(self, pos, vel, m, vol, ori, contacts, wall_contacts) -> Fields:
        g, k = self.grid, self.kernel
        shape = g.shape
        nodes = int(np.prod(shape))
        cols = [m[:, None], vol[:, None], m[:, None] * vel]
        if ori is not None:
            ll = ori[:, :, None] * ori[:, None, :]
            cols.append(m[:, None] * ll.reshape(-1, 9)[:, [0, 4, 8, 1, 2, 5]])
        grain_T = self._grain_tensors(pos, contacts, wall_contacts) if self.contact_path == "grain" else None
        if grain_T is not None:  # the contact stress in the same pass (last 9 columns)
            cols.append(grain_T)
        q = np.ascontiguousarray(np.concatenate(cols, axis=1))
        nq = q.shape[1]
        out = np.zeros((nodes, nq))
        grad = np.zeros((nodes, nq, 3)) if self.gradient == "analytic" else None
        _core.deposit_points_cart(*g._core_args(), *k._args(), pos, q, out, grad, self.nthreads)
        out = out.reshape(*shape, nq)
        rho = out[..., 0].copy()
        phi = out[..., 1].copy()
        P = out[..., 2:5].copy()
        mask = rho > 0
        V = np.zeros_like(P)
        V[mask] = P[mask] / rho[mask, None]
        O = None
        if ori is not None:
            o6 = out[..., 5:11]
            O = np.zeros(shape + (3, 3))
            idx = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]
            for c, (a, b) in enumerate(idx):
                val = np.where(mask, o6[..., c] / np.where(mask, rho, 1.0), 0.0)
                O[..., a, b] = val
                O[..., b, a] = val
        # kinetic stress, centred on the local V (second pass)
        kin = np.zeros((nodes, 6))
        _core.deposit_kinetic_cart(*g._core_args(), *k._args(), pos, vel, m,
                                   np.ascontiguousarray(V.reshape(nodes, 3)), kin, self.nthreads)
        sk = _sym6_to_full(kin.reshape(*shape, 6))
        # contacts
        sc = np.zeros(shape + (3, 3))
        t = np.zeros(shape + (3,))
        seg = self._segments(pos, contacts, wall_contacts) if self.contact_path == "segments" else None
        if grain_T is not None:
            sc = out[..., nq - 9:].reshape(*shape, 3, 3).copy()
        elif seg is not None:
            a, b, T = seg[:3]
            acc = np.zeros((nodes, 9))
            _core.deposit_segments_cart(*g._core_args(), *k._args(), a, b, T, acc, self.nthreads)
            sc = acc.reshape(*shape, 3, 3)
        if wall_contacts is not None and len(wall_contacts):
            c = np.ascontiguousarray(wall_contacts.contact_point)
            tt = np.zeros((nodes, 3))
            _core.deposit_points_cart(*g._core_args(), *k._args(), c,
                                      np.ascontiguousarray(wall_contacts.force), tt, None, self.nthreads)
            t = tt.reshape(*shape, 3)
        # velocity gradient L[..., i, j] = d V_i / d x_j
        grho = gP = None
        if self.gradient == "analytic":
            gr = grad.reshape(*shape, nq, 3)
            grho = gr[..., 0, :].copy()
            gP = gr[..., 2:5, :].copy()
            L = np.zeros(shape + (3, 3))
            L[mask] = (gP[mask] - V[mask][:, :, None] * grho[mask][:, None, :]) / rho[mask, None, None]
        else:
            L = _cart_velocity_gradient(P, rho, V, g)
        return _fields(g, k, rho, phi, P, V, O, sc, sk, L, t, mask,
                       density_gradient=grho, momentum_gradient=gP, gradient_method=self.gradient)

    # ------------------------------------------------------------------------------------------
    def _compute_rz(self, pos, vel, m, vol, ori, contacts, wall_contacts) -> Fields:
        g, k = self.grid, self.kernel
        nr, nz = g.shape
        nodes = nr * nz
        valid = np.all(np.isfinite(pos), axis=1)
        mt = m[valid].sum()
        Uz = float((m[valid] * vel[valid, 2]).sum() / mt) if mt > 0 else 0.0
        sc_in = np.ascontiguousarray(np.stack([m, vol], axis=1))
        vec_in = np.ascontiguousarray((m[:, None] * vel)[:, None, :])
        u = vel - np.array([0.0, 0.0, Uz])
        tens = [m[:, None, None] * u[:, :, None] * u[:, None, :]]
        if ori is not None:
            tens.append(m[:, None, None] * ori[:, :, None] * ori[:, None, :])
        grain_T = self._grain_tensors(pos, contacts, wall_contacts) if self.contact_path == "grain" else None
        if grain_T is not None:  # the contact stress in the same pass (the last tensor)
            tens.append(grain_T.reshape(-1, 3, 3))
        ten_in = np.ascontiguousarray(np.stack(tens, axis=1))
        nt = ten_in.shape[1]
        out_s = np.zeros((nodes, 2))
        out_v = np.zeros((nodes, 1, 3))
        out_t = np.zeros((nodes, nt, 9))
        _core.deposit_points_rz(*g._core_args(), *k._args(), pos, sc_in, vec_in, ten_in, out_s, out_v, out_t,
                                self.ntheta, self.nthreads)
        rho = out_s[:, 0].reshape(nr, nz)
        phi = out_s[:, 1].reshape(nr, nz)
        P = out_v[:, 0, :].reshape(nr, nz, 3)
        mask = rho > 0
        V = np.zeros_like(P)
        V[mask] = P[mask] / rho[mask, None]
        S = out_t[:, 0, :].reshape(nr, nz, 3, 3)
        W = V - np.array([0.0, 0.0, Uz])
        sk = S - rho[..., None, None] * W[..., :, None] * W[..., None, :]
        sk[~mask] = 0.0
        sk = 0.5 * (sk + np.swapaxes(sk, -1, -2))
        O = None
        if ori is not None:
            On = out_t[:, 1, :].reshape(nr, nz, 3, 3)
            O = np.zeros_like(On)
            O[mask] = On[mask] / rho[mask, None, None]
        sc = np.zeros((nr, nz, 3, 3))
        seg = self._segments(pos, contacts, wall_contacts) if self.contact_path == "segments" else None
        if grain_T is not None:
            sc = out_t[:, nt - 1, :].reshape(nr, nz, 3, 3)
        elif seg is not None:
            a, b, T = seg[:3]
            acc = np.zeros((nodes, 1, 9))
            if self.rz_contact_method == "ring":
                _core.deposit_segments_rz_ring(*g._core_args(), k.width, a, b, T, acc, self.ring_window,
                                               self.ring_points_per_width, self.nthreads)
            else:
                _core.deposit_segments_rz(*g._core_args(), *k._args(), a, b, np.ascontiguousarray(T[:, None, :]),
                                          acc, self.ntheta_contacts, self.segment_points_per_width,
                                          self.nthreads)
            sc = acc.reshape(nr, nz, 3, 3)
        t = np.zeros((nr, nz, 3))
        if wall_contacts is not None and len(wall_contacts):
            c = np.ascontiguousarray(wall_contacts.contact_point)
            nw = len(c)
            o_s = np.zeros((nodes, 0))
            o_v = np.zeros((nodes, 1, 3))
            o_t = np.zeros((nodes, 0, 9))
            _core.deposit_points_rz(*g._core_args(), *k._args(), c, np.zeros((nw, 0)),
                                    np.ascontiguousarray(wall_contacts.force[:, None, :]), np.zeros((nw, 0, 9)),
                                    o_s, o_v, o_t, self.ntheta, self.nthreads)
            t = o_v[:, 0, :].reshape(nr, nz, 3)
        L = _cyl_velocity_gradient(P, rho, V, g)
        return _fields(g, k, rho, phi, P, V, O, sc, sk, L, t, mask, gradient_method="central")


def _fields(g, k, rho, phi, P, V, O, sc, sk, L, t, mask, **gradients) -> Fields:
    """Fields from the deposited ones and the velocity gradient L (1/s): the strain rate D = sym(L) and its
    magnitude sqrt(2 D':D') (1/s, 0 where there is no mass)."""
    D = 0.5 * (L + np.swapaxes(L, -1, -2))
    gam = _sym_dev_magnitude(D)
    gam[~mask] = 0.0
    return Fields(grid=g, kernel=k, density=rho, packing_fraction=phi, momentum=P, velocity=V, orientation=O,
                  contact_stress=sc, kinetic_stress=sk, velocity_gradient=L, shear_rate=D,
                  shear_rate_magnitude=gam, wall_force_density=t, mask=mask, **gradients)


def _sym6_to_full(a6):
    out = np.zeros(a6.shape[:-1] + (3, 3))
    for c, (a, b) in enumerate([(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]):
        out[..., a, b] = a6[..., c]
        out[..., b, a] = a6[..., c]
    return out


def _central_diff(f, h, axis, periodic=False):
    """Second-order central differences (second-order one-sided at non-periodic ends)."""
    if periodic:
        return (np.roll(f, -1, axis=axis) - np.roll(f, 1, axis=axis)) / (2 * h)
    return np.gradient(f, h, axis=axis, edge_order=2)


def _quotient(dP, drho, rho, V, mask):
    """d V_i = (d P_i - V_i d rho)/rho where rho > 0, else 0."""
    out = np.zeros_like(dP)
    out[mask] = (dP[mask] - V[mask] * drho[mask, None]) / rho[mask, None]
    return out


def _cart_velocity_gradient(P, rho, V, g: CartesianGrid):
    """L[..., i, j] = d V_i / d x_j = (d_j P_i - V_i d_j rho)/rho with second-order central differences of
    the smooth additive fields P and rho (differencing V itself would see the jump to 0 at the edge of the
    support, and would not be exactly Galilean invariant)."""
    mask = rho > 0
    L = np.zeros(P.shape + (3,))
    for j in range(3):
        if g.shape[j] < 3:
            continue
        dP = _central_diff(P, g.spacing[j], axis=j, periodic=g.periodic[j])
        dr = _central_diff(rho, g.spacing[j], axis=j, periodic=g.periodic[j])
        L[..., :, j] = _quotient(dP, dr, rho, V, mask)
    return L


def _cyl_velocity_gradient(P, rho, V, g: AxisymmetricGrid):
    """grad V in cylindrical components, L[..., i, j] = (grad V)_{ij} = e_j . grad V_i  (i, j in r, theta, z)
    of an axisymmetric field: d V_i = (d P_i - V_i d rho)/rho with central differences of P and rho; at
    the first radial cell mirror (ghost) values P_r(-r) = -P_r(r), P_theta(-r) = -P_theta(r),
    P_z(-r) = P_z(r), rho(-r) = rho(r) keep the stencil centred; plus the curvature terms -V_theta/r
    and V_r/r."""
    nr, nz = g.shape
    mask = rho > 0
    r = g.r[:, None]
    L = np.zeros((nr, nz, 3, 3))
    parity = np.array([-1.0, -1.0, 1.0])
    Pg = np.concatenate([P[:1] * parity, P], axis=0)
    rg = np.concatenate([rho[:1], rho], axis=0)
    if nr >= 2:
        dPdr = np.gradient(Pg, g.dr, axis=0, edge_order=2)[1:]
        drdr = np.gradient(rg, g.dr, axis=0, edge_order=2)[1:]
    else:
        dPdr = np.zeros_like(P)
        drdr = np.zeros_like(rho)
    if nz >= 3:
        dPdz = np.gradient(P, g.dz, axis=1, edge_order=2)
        drdz = np.gradient(rho, g.dz, axis=1, edge_order=2)
    else:
        dPdz = np.zeros_like(P)
        drdz = np.zeros_like(rho)
    dVdr = _quotient(dPdr, drdr, rho, V, mask)
    dVdz = _quotient(dPdz, drdz, rho, V, mask)
    Vr, Vt = V[..., 0], V[..., 1]
    L[..., 0, 0] = dVdr[..., 0]
    L[..., 0, 1] = -Vt / r
    L[..., 0, 2] = dVdz[..., 0]
    L[..., 1, 0] = dVdr[..., 1]
    L[..., 1, 1] = Vr / r
    L[..., 1, 2] = dVdz[..., 1]
    L[..., 2, 0] = dVdr[..., 2]
    L[..., 2, 2] = dVdz[..., 2]
    L[~mask] = 0.0
    return L
