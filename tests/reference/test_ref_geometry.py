"""Geometry kernels of the reference engine against dense sampling (hypothesis property tests)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar

from silowf.reference import _refstep as K

coord = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
vec = st.tuples(coord, coord, coord).map(np.array)


def point_seg_dist(p, Q0, v):
    vv = v @ v
    t = 0.0 if vv == 0 else np.clip(((p - Q0) @ v) / vv, 0, 1)
    return np.linalg.norm(p - (Q0 + t * v))


def ref_seg_seg(P0, u, Q0, v, n=2001):
    """min over s of the exact point-segment distance: dense grid + bounded refinement (convex)."""
    s = np.linspace(0, 1, n)
    pts = P0[None, :] + s[:, None] * u[None, :]
    vv = v @ v
    t = np.zeros(n) if vv == 0 else np.clip(((pts - Q0) @ v) / vv, 0, 1)
    f = np.linalg.norm(pts - (Q0[None, :] + t[:, None] * v[None, :]), axis=1)
    k = int(np.argmin(f))
    lo, hi = s[max(k - 1, 0)], s[min(k + 1, n - 1)]
    # refine the squared distance (smooth; the distance has a kink where it reaches 0)
    r = minimize_scalar(lambda x: point_seg_dist(P0 + x * u, Q0, v) ** 2, bounds=(lo, hi), method="bounded",
                        options={"xatol": 1e-13})
    return min(f[k], np.sqrt(r.fun))


@settings(max_examples=150, deadline=None)
@given(vec, vec, vec, vec, st.booleans(), st.booleans())
def test_seg_seg_distance_matches_sampling(P0, u, Q0, v, zero_u, zero_v):
    if zero_u:
        u = 0 * u
    if zero_v:
        v = 0 * v
    ref = ref_seg_seg(P0, u, Q0, v)
    d_fast = np.sqrt(K.seg_seg_dist2_fast(P0, u, Q0, v))
    tol = 1e-9
    for fn in (K.seg_seg_contact, K.seg_seg_contact_fast):
        s, t = fn(P0, u, Q0, v, tol)
        assert 0 <= s <= 1 and 0 <= t <= 1
        d = np.linalg.norm(P0 + s * u - Q0 - t * v)
        assert d <= ref + tol + 1e-9, (d, ref)
        assert d >= ref - 1e-9
    assert abs(d_fast - ref) <= 1e-9


@settings(max_examples=150, deadline=None)
@given(vec, vec, vec, vec)
def test_fast_path_equals_general_routine(P0, u, Q0, v):
    tol = 1e-9
    s1, t1 = K.seg_seg_contact(P0, u, Q0, v, tol)
    s2, t2 = K.seg_seg_contact_fast(P0, u, Q0, v, tol)
    p1, p2 = P0 + s1 * u, P0 + s2 * u
    q1, q2 = Q0 + t1 * v, Q0 + t2 * v
    # both are valid contact points of the definition (differences of order tol, or sqrt(tol) scale
    # inside the flat region when the general routine clips an asymmetric interval)
    assert np.linalg.norm(p1 - p2) < 1e-4 and np.linalg.norm(q1 - q2) < 1e-4
    d1, d2 = np.linalg.norm(p1 - q1), np.linalg.norm(p2 - q2)
    assert abs(d1 - d2) < 2 * tol + 1e-12


def circle_dist(p, R):
    return np.hypot(np.hypot(p[0], p[1]) - R, p[2])


def ref_seg_circle(P0, u, R, n=40001):
    s = np.linspace(0, 1, n)
    pts = P0[None, :] + s[:, None] * u[None, :]
    d = np.hypot(np.hypot(pts[:, 0], pts[:, 1]) - R, pts[:, 2])
    return d.min()


@settings(max_examples=200, deadline=None)
@given(vec, vec, st.floats(0.05, 1.5))
def test_seg_circle_distance_matches_sampling(P0, u, R):
    d, s = K.seg_circle_distance(P0, u, R)
    ref = ref_seg_circle(P0, u, R)
    assert d <= ref + 1e-12  # never worse than the dense sampling (finds the global minimum)
    assert d >= ref - np.linalg.norm(u) / 40000 - 1e-12
    assert abs(circle_dist(P0 + s * u, R) - d) < 1e-12


@settings(max_examples=150, deadline=None)
@given(vec, vec, st.floats(0.05, 1.5), st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_seg_circle_distance_on_a_part_matches_sampling(P0, u, R, a, b):
    """The search restricted to s in [lo, hi] (the engine's two sides of the point nearest the axis)."""
    lo, hi = min(a, b), max(a, b)
    d, s = K.seg_circle_distance(P0, u, R, lo, hi)
    ref = ref_seg_circle(P0 + lo * u, (hi - lo) * u, R)
    assert lo <= s <= hi
    assert d <= ref + 1e-12
    assert d >= ref - (hi - lo) * np.linalg.norm(u) / 40000 - 1e-12
    assert abs(circle_dist(P0 + s * u, R) - d) < 1e-12


@pytest.mark.parametrize(
    "P0,u,expect",
    [
        ((0, 0, -1), (0, 0, 2), 0.5),  # on the axis: every rim point at distance R
        ((-1, 0, 0), (2, 0, 0), 0.0),  # in the plane, through the rim twice
        ((-1, 0.5, 0), (2, 0, 0), 0.0),  # in the plane, crossing the circle
        ((-1, 0.5, 0.1), (2, 0, 0), 0.1),  # parallel to the plane
        ((-1, 0.5, 0.0), (2, 0, 0), 0.0),
        ((-1, 0.5 + 1e-9, 0.0), (2, 0, 0), 0.0),
        ((-1, 0.5, 0.0), (0, 0, 0), np.hypot(np.hypot(1, 0.5) - 0.5, 0)),  # zero length
    ],
)
def test_seg_circle_degenerate(P0, u, expect):
    R = 0.5
    P0, u = np.array(P0, float), np.array(u, float)
    d, s = K.seg_circle_distance(P0, u, R)
    if np.allclose(P0[:2], 0) and np.allclose(u[:2], 0):
        expect = np.hypot(R, 0.0)  # nearest axis point is z = 0
    if np.allclose(u, [2, 0, 0]) and P0[1] == 0.5 + 1e-9:
        expect = ref_seg_circle(P0, u, R)
    assert d == pytest.approx(expect, abs=1e-9)


def test_seg_circle_tangent():
    # a segment tangent to the circle at (0, R, 0) in the plane, and one slightly above it
    R = 0.5
    for z in (0.0, 1e-6, 1e-3):
        d, s = K.seg_circle_distance(np.array([-1.0, R, z]), np.array([2.0, 0, 0]), R)
        assert d == pytest.approx(z, abs=1e-9)
        assert s == pytest.approx(0.5, abs=1e-4)


def test_inertia_formula():
    d, rho = 2.4e-3, 1120.0
    m, ipar, iperp = K.spherocylinder_inertia(d, d, rho)
    assert ipar == iperp == pytest.approx(0.4 * m * (d / 2) ** 2, rel=1e-14)
    # long rod: I_perp -> m L^2 / 12 (cylinder), I_par -> m r^2 / 2
    L = 200 * d
    m, ipar, iperp = K.spherocylinder_inertia(d, L, rho)
    assert iperp == pytest.approx(m * L**2 / 12, rel=2e-2)
    assert ipar == pytest.approx(0.5 * m * (d / 2) ** 2, rel=1e-2)
    # numerical integration of a spherocylinder (Monte Carlo-free: fine grid) for L/d = 3
    L = 3 * d
    r = d / 2
    h = np.linspace(-L / 2, L / 2, 301)
    g = np.linspace(-r, r, 121)
    X, Y, Z = np.meshgrid(h, g, g, indexing="ij")
    sx = np.clip(X, -(L - d) / 2, (L - d) / 2)
    inside = (X - sx) ** 2 + Y**2 + Z**2 <= r * r
    dv = (h[1] - h[0]) * (g[1] - g[0]) ** 2
    mm = rho * inside.sum() * dv
    ip = rho * ((Y**2 + Z**2) * inside).sum() * dv
    iq = rho * ((X**2 + Z**2) * inside).sum() * dv
    m, ipar, iperp = K.spherocylinder_inertia(d, L, rho)
    assert m == pytest.approx(mm, rel=1e-2)
    assert ipar == pytest.approx(ip, rel=2e-2)
    assert iperp == pytest.approx(iq, rel=1e-2)
