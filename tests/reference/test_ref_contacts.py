"""Single force evaluations ("reference step") on hard configurations."""

import numpy as np
import pytest
from refhelp import D, rot
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar

from silowf.reference import SiloGeometry, evaluate_forces, params_from_paper, spherocylinder_mass_inertia
from silowf.reference.fill import segment_distances

r = D / 2
EX, EY, EZ = np.eye(3)


def two(p, x1, a1, x2, a2, **kw):
    return evaluate_forces(p, np.array([x1, x2], float), np.array([a1, a2], float), **kw)


# ---------------------------------------------------------------- parallel / nearly parallel
@pytest.mark.parametrize("angle", [0.0, 1e-12, 1e-8, 1e-4])
def test_rod_on_rod_twisted_about_normal(rod, angle):
    """Upper rod twisted about the common normal: closest point stays at the centre, no torque."""
    dl = 1e-3 * D
    a2 = rot(EZ, angle) @ EX
    f, t, c = two(rod, (0, 0, 0), EX, (0, 0, D - dl), a2)
    F = rod.kn * dl
    assert f[1] == pytest.approx([0, 0, F], rel=1e-9, abs=1e-10 * F)
    assert np.abs(t).max() < 1e-8 * F * rod.L  # round-off of the flat-region interval
    assert np.allclose(c["contact_point"][0], [0, 0, (D - dl) / 2], atol=1e-9)


def test_rod_on_rod_tilted_continuous(rod):
    """Upper rod tilted in the vertical plane through its axis: the contact point moves from the
    overlap midpoint (parallel) to the lower end continuously; the force stays along the true
    normal (+z here) and its magnitude changes by no more than kn * (height change)."""
    dl = 1e-3 * D
    shift = 0.3 * (rod.L - D)  # partial overlap: interval [shift - l/2, l/2] on the lower rod
    hl = 0.5 * (rod.L - D)
    angles = np.concatenate([[0.0], np.logspace(-14, -2, 241)])
    xs, fz, fx = [], [], []
    for th in angles:
        a2 = rot(EY, th) @ EX  # right end goes down for th > 0
        f, t, c = two(rod, (0, 0, 0), EX, (shift, 0, D - dl), a2)
        assert len(c["i"]) == 1
        xs.append(c["contact_point"][0, 0])
        fz.append(f[1, 2])
        fx.append(f[1, 0])
    xs, fz, fx = map(np.array, (xs, fz, fx))
    mid = 0.5 * ((shift - hl) + hl)
    # midpoint of the overlap interval, widened by sqrt(2 f tol) ~ 1e-7 m at the clamped end
    assert xs[0] == pytest.approx(mid, abs=1e-4 * D)
    assert xs[1] == pytest.approx(mid, abs=1e-4 * D)  # 1e-14
    assert np.all(np.diff(xs) >= -1e-12)  # monotone towards the lower end
    assert np.max(np.diff(xs)) < 0.1 * (2 * hl)  # no jump on this 5 %-spaced angle grid
    # ends at the lower rod's right end (normal perpendicular to the tilted rod: offset D/2 sin)
    assert xs[-1] == pytest.approx(hl + 0.5 * D * np.sin(angles[-1]), abs=1e-3 * D)
    # the normal is perpendicular to the upper rod (end of rod 0 against the side of rod 1)
    assert np.all(np.abs(fx) <= np.abs(fz) * (1.001 * np.sin(angles) + 1e-9))
    F0 = rod.kn * dl
    dz = hl * np.sin(angles) + 2 * hl * (1 - np.cos(angles))
    assert np.all(np.abs(fz - F0) <= rod.kn * (dz + 2e-9 * D) + 1e-12)


@pytest.mark.parametrize("angle", [0.0, 1e-12, 1e-8, 1e-4])
def test_rod_on_rod_side_by_side_parallel(rod, angle):
    """Horizontal neighbours (normal along y), nearly parallel: force along the normal, no torque
    when exactly aligned and centred."""
    dl = 1e-3 * D
    a2 = rot(EZ, angle) @ EX
    f, t, c = two(rod, (0, 0, 0), EX, (0, D - dl, 0), a2)
    hl = 0.5 * (rod.L - D)
    true_dist = segment_distances(np.array([-hl, 0, 0]), np.array([2 * hl, 0, 0]),
                                  np.array([0, D - dl, 0]) - hl * a2, 2 * hl * a2)
    assert f[1, 1] == pytest.approx(rod.kn * (D - true_dist), rel=1e-9)
    # the true normal is perpendicular to one of the two axes: |F_x| <= sin(angle) F
    assert abs(f[1, 0]) <= (np.sin(angle) + 1e-9) * f[1, 1] and abs(f[1, 2]) < 1e-12 * f[1, 1]
    if angle == 0.0:
        assert np.abs(t).max() < 1e-12 * f[1, 1] * D


def test_rod_lying_on_base_no_torque(rod):
    dl = 1e-4 * D
    geo = SiloGeometry(cylinder=False, R_orifice=0.0)
    f, t, c = evaluate_forces(rod, [[0, 0, r - dl]], [EX], geometry=geo)
    assert len(c["i"]) == 2  # vertex-face contacts at both ends
    assert f[0] == pytest.approx([0, 0, 2 * rod.kn * dl], rel=1e-12, abs=1e-15)
    assert np.abs(t).max() < 1e-12 * rod.kn * dl * rod.L


# ---------------------------------------------------------------- caps, T, crossed
def test_cap_to_cap(rod):
    dl = 1e-3 * D
    f, t, c = two(rod, (0, 0, 0), EX, (rod.L - dl, 0, 0), EX)
    assert f[1] == pytest.approx([rod.kn * dl, 0, 0], rel=1e-9, abs=1e-15)
    assert np.abs(t).max() < 1e-15
    assert c["contact_point"][0, 0] == pytest.approx((rod.L - dl) / 2, abs=1e-11)


def test_cap_to_side_T(rod):
    dl = 1e-3 * D
    f, t, c = two(rod, (0, 0, 0), EX, (0.2 * D, 0, r + rod.L / 2 - dl), EZ)
    assert f[1] == pytest.approx([0, 0, rod.kn * dl], rel=1e-9, abs=1e-15)
    # torque on the horizontal rod from a force at x = 0.2 D: tau_y = -x F
    assert t[0, 1] == pytest.approx(0.2 * D * rod.kn * dl, rel=1e-6)
    assert np.abs(t[1]).max() < 1e-15


def test_crossed_90(rod):
    dl = 1e-3 * D
    f, t, c = two(rod, (0, 0, 0), EX, (0, 0, D - dl), EY)
    assert f[1] == pytest.approx([0, 0, rod.kn * dl], rel=1e-9, abs=1e-15)
    assert np.abs(t).max() < 1e-15


@pytest.mark.parametrize("sep", [0.3, 1e-3, 0.0])
def test_deep_overlap_finite(rod, sep):
    """delta > r (down to coincident crossing axes): finite force along the crossing normal."""
    f, t, c = two(rod, (0, 0, 0), EX, (0, 0, sep * D), EY)
    assert np.all(np.isfinite(f)) and np.all(np.isfinite(t))
    assert abs(f[1, 2]) == pytest.approx(rod.kn * (D - sep * D), rel=1e-9)
    assert np.abs(f[1, :2]).max() < 1e-9 * abs(f[1, 2])


def test_exactly_at_cutoff(rod):
    f, t, c = two(rod, (0, 0, 0), EX, (0, 0, D), EY)
    assert len(c["i"]) == 0 and np.abs(f).max() == 0.0
    f, t, c = two(rod, (0, 0, 0), EX, (0, 0, D * (1 - 1e-12)), EY)
    assert len(c["i"]) == 1 and 0 < f[1, 2] < 1e-10


# ---------------------------------------------------------------- spheres and zero-length rods
def sphere_sphere_reference(p, x, v, w, d, m):
    """LIGGGHTS hooke/stiffness + history for two spheres, first contact step (shear = vt dt)."""
    n = x[0] - x[1]
    dist = np.linalg.norm(n)
    n /= dist
    ri, rj = d[0] / 2, d[1] / 2
    delta = ri + rj - dist
    c = 0.5 * ((x[0] - ri * n) + (x[1] + rj * n))
    vrel = v[0] + np.cross(w[0], c - x[0]) - v[1] - np.cross(w[1], c - x[1])
    vn = vrel @ n
    vt = vrel - vn * n
    meff = m[0] * m[1] / (m[0] + m[1])
    Fn = p.kn * delta - meff * p.gamman_gg * vn
    shear = vt * p.dt
    Ft = -p.kt * shear
    if np.linalg.norm(Ft) > p.mu_gg * abs(Fn):
        Ft *= p.mu_gg * abs(Fn) / np.linalg.norm(Ft)
    else:
        Ft = Ft - meff * p.gammat_gg * vt
    F = Fn * n + Ft
    return F, np.cross(c - x[0], F), np.cross(c - x[1], -F)


@pytest.mark.parametrize("seed", range(5))
def test_zero_length_rod_equals_sphere(rod, seed):
    rng = np.random.default_rng(seed)
    d = np.array([D, 1.3 * D])
    L = d.copy()  # zero segment length: spheres (grain 0 is a "rod" with L = d)
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    x = np.array([[0, 0, 0], -(d.sum() / 2 - 1e-3 * D) * n])
    v = rng.normal(size=(2, 3)) * 0.05
    w = rng.normal(size=(2, 3)) * 20
    axes = rng.normal(size=(2, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    f, t, c = evaluate_forces(rod, x, axes, v, w, diameters=d, lengths=L)
    m = np.array([spherocylinder_mass_inertia(di, di, rod.density)[0] for di in d])
    F, T0, T1 = sphere_sphere_reference(rod, x, v, w, d, m)
    assert f[0] == pytest.approx(F, rel=1e-9, abs=1e-12 * np.abs(F).max())
    assert t[0] == pytest.approx(T0, rel=1e-9, abs=1e-12 * np.abs(T0).max())
    assert t[1] == pytest.approx(T1, rel=1e-9, abs=1e-12 * np.abs(T1).max())


# ---------------------------------------------------------------- walls
def test_rod_on_orifice_rim_one_cap_in_hole(rod):
    """Rod tilted 30 deg down into the hole, lower cap below the plate: it touches the rim edge; the
    force is along the rim-to-segment normal with magnitude kn (r - distance)."""
    Ro = 3 * D
    geo = SiloGeometry(cylinder=False, R_orifice=Ro, plug=False)
    th = np.deg2rad(30)
    a = np.array([np.cos(th), 0, np.sin(th)])  # rising outwards over the plate
    nrm = np.array([-np.sin(th), 0, np.cos(th)])  # perpendicular to the axis, upward
    # the segment passes at distance r - 1e-3 D over the rim point (Ro, 0, 0)
    x = np.array([Ro, 0, 0]) + (r - 1e-3 * D) * nrm
    f, t, c = evaluate_forces(rod, [x], [a], geometry=geo)
    assert len(c["i"]) == 1 and c["wall"][0] == 2
    assert c["overlap"][0] == pytest.approx(1e-3 * D, rel=1e-6)
    assert f[0] == pytest.approx(rod.kn * 1e-3 * D * nrm, rel=1e-6, abs=1e-9)
    # lower end really is inside the hole, below the plate
    lo = x - 0.5 * (rod.L - D) * a
    assert np.hypot(lo[0], lo[1]) < Ro and lo[2] < 0
    # with the plug in place the same rod rests on the plug plane instead (vertex contact, +z)
    f2, t2, c2 = evaluate_forces(rod, [x], [a], geometry=SiloGeometry(cylinder=False, R_orifice=Ro, plug=True))
    assert np.all(c2["wall"] == 3) and f2[0, 2] > 0


def test_rod_tangent_to_cylinder(rod):
    """Horizontal rod tangent to the wall direction at x = R: both ends touch, net force radial, no
    torque; a vertical rod along the wall: two vertex contacts, no torque."""
    R = 10 * D
    geo = SiloGeometry(R_silo=R, base=False)
    hl = 0.5 * (rod.L - D)
    dl = 1e-3 * D
    rho_end = R - r + dl
    xc = np.sqrt(rho_end**2 - hl**2)
    f, t, c = evaluate_forces(rod, [[xc, 0, 0]], [EY], geometry=geo)
    assert len(c["i"]) == 2 and np.all(c["wall"] == 1)
    assert f[0, 1] == pytest.approx(0, abs=1e-12 * abs(f[0, 0]))
    assert f[0, 0] < 0 and abs(f[0, 0]) == pytest.approx(2 * rod.kn * dl * xc / rho_end, rel=1e-9)
    assert np.abs(t[0]).max() < 1e-12 * rod.kn * dl * rod.L
    f, t, c = evaluate_forces(rod, [[R - r + dl, 0, 0]], [EZ], geometry=geo)
    assert len(c["i"]) == 2
    assert f[0] == pytest.approx([-2 * rod.kn * dl, 0, 0], rel=1e-9, abs=1e-15)
    assert np.abs(t[0]).max() < 1e-12 * rod.kn * dl * rod.L


def test_rod_bridging_the_orifice_rests_on_the_rim_with_both_caps():
    """A horizontal rod a little shorter than the hole (caps just inside the rim) bridges it: it touches
    the rim twice, once per cap, each with the overlap of the cap sphere against the rim circle; the
    horizontal parts cancel and there is no torque — in any azimuth."""
    p = params_from_paper(D, 6 * D, 1120.0, k=2e4)
    hl = 0.5 * (p.L - D)
    eps, dl = 0.05 * D, 1e-3 * D
    Ro = hl + eps
    geo = SiloGeometry(cylinder=False, R_orifice=Ro, plug=False)
    z = np.sqrt((r - dl) ** 2 - eps**2)  # each cap's centre at distance r - dl from the rim
    for phi in (0.0, 0.7, 2.0):
        a = np.array([np.cos(phi), np.sin(phi), 0.0])
        f, t, c = evaluate_forces(p, [[0, 0, z]], [a], geometry=geo)
        assert len(c["i"]) == 2 and np.all(c["wall"] == 2)
        assert c["overlap"] == pytest.approx([dl, dl], rel=1e-6)
        assert f[0] == pytest.approx([0, 0, 2 * p.kn * dl * z / (r - dl)], rel=1e-6, abs=1e-9 * p.kn * dl)
        assert np.abs(t[0]).max() < 1e-9 * p.kn * dl * p.L


@pytest.mark.slow
@settings(max_examples=60, deadline=None)
@given(st.floats(-0.3, 0.3), st.floats(0.0, 2 * np.pi), st.floats(0.55, 0.99), st.floats(0.55, 0.99),
       st.floats(-0.15, 0.15))
@example(shift=0.1, phi=0.0, h0=0.75, h1=0.75, off=0.0)  # an end exactly on the rim circle (CI, 2026-12-13)
@example(shift=-0.25, phi=0.0, h0=0.8984375, h1=0.900390625, off=0.0)  # rim minimum 9e-5 D over the plate
def test_bridging_rod_rim_forces_match_dense_sampling(shift, phi, h0, h1, off):
    """A rod across the hole at a random azimuth, height, tilt and offset: its base forces equal those of
    an independent NumPy evaluation — on each side of the segment's point nearest the axis, the closest
    rim point by dense sampling, F = kn (r - d) n, plus the plate under an end that lies beyond the rim."""
    p = params_from_paper(D, 6 * D, 1120.0, k=2e4)
    hl = 0.5 * (p.L - D)
    Ro = hl + 0.1 * D
    geo = SiloGeometry(cylinder=False, R_orifice=Ro, plug=False)
    a = np.array([np.cos(phi), np.sin(phi), 0.0])
    b = np.array([-np.sin(phi), np.cos(phi), 0.0])
    P0 = -hl * a + off * D * b + shift * D * a + np.array([0, 0, h0 * r])
    P1 = hl * a + off * D * b + shift * D * a + np.array([0, 0, h1 * r])
    x, u = 0.5 * (P0 + P1), (P1 - P0) / np.linalg.norm(P1 - P0)
    f, t, c = evaluate_forces(p, [x], [u], geometry=geo, lengths=[np.linalg.norm(P1 - P0) + D])
    # independent evaluation: dense sampling, each side's minimum refined to round-off (the engine's rule
    # accepts an inner point within 1e-6 r of the rim circle; sampling alone resolves only ~1e-5 D)
    def point(t):
        return P0 + np.multiply.outer(t, P1 - P0)

    def rim_distance(t):
        q = point(t)
        return np.hypot(np.hypot(q[..., 0], q[..., 1]) - Ro, q[..., 2])

    s = np.linspace(0.0, 1.0, 400001)
    dist = rim_distance(s)
    sm = int(np.argmin(np.hypot(*point(s)[:, :2].T)))
    F, T, n_contacts = np.zeros(3), np.zeros(3), 0
    for part in (slice(0, sm + 1), slice(sm, None)):
        k = int(np.argmin(dist[part])) + part.start
        if k == sm:
            continue
        tk = s[k]
        if 0 < k < len(s) - 1:
            tk = minimize_scalar(rim_distance, bounds=(s[k - 1], s[k + 1]), method="bounded",
                                 options={"xatol": 1e-15}).x
        pk, d_k = point(tk), rim_distance(tk)
        rho_k = np.hypot(pk[0], pk[1])
        at_end = min(tk, 1.0 - tk) * np.linalg.norm(P1 - P0) <= 1e-9 * r
        # an end on or beyond the rim circle lies on the plate instead (below)
        if d_k >= r or (rho_k >= Ro if at_end else rho_k > Ro + 1e-6 * r):
            continue
        q = Ro * np.array([pk[0], pk[1], 0.0]) / rho_k
        n = (pk - q) / d_k
        Fk = p.kn * (r - d_k) * n
        F, T, n_contacts = F + Fk, T + np.cross(0.5 * (q + pk - r * n) - x, Fk), n_contacts + 1
    for e in (P0, P1):  # an end beyond the rim lies on the plate (vertex-face contact)
        if np.hypot(e[0], e[1]) >= Ro and e[2] < r:
            Fk = np.array([0.0, 0.0, p.kn * (r - e[2])])
            F, T = F + Fk, T + np.cross(np.array([e[0], e[1], 0.5 * (e[2] - r)]) - x, Fk)
            n_contacts += 1
    assert len(c["i"]) == n_contacts
    scale = p.kn * r
    assert f[0] == pytest.approx(F, abs=2e-4 * scale)
    assert t[0] == pytest.approx(T, abs=2e-4 * scale * p.L)
