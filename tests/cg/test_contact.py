"""One contact: totals, psi against brute-force quadrature, the divergence identity; psi geometry."""
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import cg

KERNELS = ["gaussian", "shifted_gaussian", "lucy"]
W = 0.25


def _brute_psi(k, a, b, x, n=400001):
    """Trapezoid in s of the same truncated kernel; the clip points (where the integrand jumps) are
    added as nodes so the rule sees the discontinuity exactly."""
    a, b, x = (np.asarray(v, float) for v in (a, b, x))
    e = b - a
    B = np.linalg.norm(e)
    s = np.linspace(0, 1, n)
    # clip points: |x - a - s e| = rc
    p = x - a
    qa, qb, qc = B * B, -2 * p @ e, p @ p - k.cutoff ** 2
    disc = qb * qb - 4 * qa * qc
    if disc > 0:
        extra = [(-qb - np.sqrt(disc)) / (2 * qa), (-qb + np.sqrt(disc)) / (2 * qa)]
        extra = [t for t in extra if 0 < t < 1]
        s = np.unique(np.concatenate([s, extra, np.nextafter(extra, 2), np.nextafter(extra, -1)]))
    pts = a + s[:, None] * e
    d = np.linalg.norm(x - pts, axis=1)
    v = k(d)
    inside = d < k.cutoff
    v = np.where(inside, v, 0.0)
    return np.trapezoid(v, s)


@pytest.mark.parametrize("name", KERNELS)
def test_single_contact_total(name):
    k = cg.Kernel(name, W, 4.0)
    ri, rj = np.array([0.05, -0.1, 0.2]), np.array([0.4, 0.25, -0.15])
    F = np.array([0.3, -1.2, 0.7])
    h = W / 5
    g = cg.CartesianGrid.from_spacing((-1.3,) * 3, (1.5,) * 3, h)
    fl = cg.CoarseGraining(g, k).compute(np.array([ri, rj]), np.zeros((2, 3)), [1, 1], [1, 1],
                                         contacts=cg.Contacts([0], [1], [F]))
    S = fl.integrate("contact_stress")
    ref = np.outer(F, ri - rj)
    tol = 1e-6 if name != "gaussian" else 2e-5  # hard cut: lattice sum of a jump (see test_integrals)
    assert np.abs(S - ref).max() < tol * np.abs(ref).max()


def test_contact_pressure_positive_under_compression():
    k = cg.Kernel("gaussian", W, 4.0)
    ri, rj = np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.5])
    F = np.array([0.0, 0.0, -1.0])  # on i (below) from j (above): j pushes i down -> compression
    g = cg.CartesianGrid.from_spacing((-1.2,) * 3, (1.2,) * 3, W / 2)
    fl = cg.CoarseGraining(g, k).compute(np.array([ri, rj]), np.zeros((2, 3)), [1, 1], [1, 1],
                                         contacts=cg.Contacts([0], [1], [F]))
    assert fl.contact_pressure.min() >= 0 and fl.contact_pressure.max() > 0
    assert fl.contact_stress[..., 2, 2].max() > 0


@pytest.mark.parametrize("name", KERNELS)
def test_psi_vs_brute_force(name):
    k = cg.Kernel(name, W, 4.0)
    rng = np.random.default_rng(0)
    a, b = np.array([0.1, -0.2, 0.0]), np.array([0.6, 0.3, 0.4])
    x = np.concatenate([rng.uniform(-1.2, 1.7, (20, 3)), a + rng.normal(scale=0.3, size=(10, 3))])
    got = k.psi(a, b, x)
    ref = np.array([_brute_psi(k, a, b, xi) for xi in x])
    assert np.abs(got - ref).max() < 1e-8 * np.abs(ref).max()


@pytest.mark.parametrize("name", KERNELS)
def test_divergence_identity(name):
    """r_ij . grad psi = phi(r - r_j) - phi(r - r_i) pointwise (psi from r_i to r_j, r_ij = r_i - r_j ...
    here written for the segment a -> b: (b - a) . grad psi = phi(r - a) - phi(r - b))."""
    k = cg.Kernel(name, W, 4.0)
    rng = np.random.default_rng(1)
    a, b = np.array([0.0, 0.1, -0.1]), np.array([0.5, -0.2, 0.3])
    x = rng.uniform(-1.1, 1.6, (3000, 3))
    da = np.linalg.norm(x - a, axis=1)
    db = np.linalg.norm(x - b, axis=1)
    # away from the spheres where the hard-cut kernel jumps
    keep = (np.abs(da - k.cutoff) > 1e-3) & (np.abs(db - k.cutoff) > 1e-3)
    x = x[keep]
    e = b - a
    d = 1e-4 * W * e / np.linalg.norm(e)
    deriv = (k.psi(a, b, x + d) - k.psi(a, b, x - d)) / (2e-4 * W) * np.linalg.norm(e)
    rhs = k(np.linalg.norm(x - a, axis=1)) - k(np.linalg.norm(x - b, axis=1))
    assert np.abs(deriv - rhs).max() < 1e-7 * k(0.0)


coord = st.floats(-2.0, 2.0, allow_nan=False, allow_infinity=False)
vec = st.tuples(coord, coord, coord).map(np.array)


@settings(max_examples=60, deadline=None)
@given(a=vec, b=vec, x=vec, t=st.floats(0.05, 0.95), name=st.sampled_from(KERNELS))
@example(a=np.zeros(3), b=np.array([0.0, 0.0, 6.297237582889937e-146]), x=np.zeros(3), t=0.5, name="gaussian")
@example(a=np.array([0.0, 0.0, 6.3e-146]), b=np.zeros(3), x=np.zeros(3), t=0.5, name="shifted_gaussian")
def test_psi_properties(a, b, x, t, name):
    k = cg.Kernel(name, 0.4, 4.0)
    p = k.psi(a, b, x[None])[0]
    # symmetric in the ends, non-negative, bounded by max phi
    assert p >= -1e-15 * k(0.0)
    assert p <= k(0.0) * (1 + 1e-12)
    assert abs(k.psi(b, a, x[None])[0] - p) <= 1e-12 * k(0.0)
    # additive along the segment: |ab| psi(a, b) = |am| psi(a, m) + |mb| psi(m, b)
    m = a + t * (b - a)
    B = np.linalg.norm(b - a)
    if B > 1e-6:
        lhs = B * p
        rhs = np.linalg.norm(m - a) * k.psi(a, m, x[None])[0] + np.linalg.norm(b - m) * k.psi(m, b, x[None])[0]
        assert abs(lhs - rhs) <= 1e-11 * k(0.0) * max(B, 1.0)
    # zero beyond the capsule of radius rc around the segment
    far = x + 10.0 * k.cutoff * np.array([1.0, 0.0, 0.0])
    if np.min(np.linalg.norm(np.array([a, b]) - far, axis=1)) > 6 * k.cutoff:
        assert k.psi(a, b, far[None])[0] == 0.0
    # a degenerate segment is the point kernel
    assert abs(k.psi(a, a, x[None])[0] - k(np.linalg.norm(x - a))) <= 1e-14 * k(0.0)
