"""rz_contact_method="ring": contact segments on (r, z) grids with the azimuthally averaged untruncated
Gaussian (closed form in theta via I0e/I1e, Gauss-Legendre along the segment, rank-n window update).
Checked against brute-force quadrature of the same kernel (trapezoid in theta, high-order Gauss in s),
for totals, and against the truncated-kernel quadrature method."""
import numpy as np
import pytest

import cg
from cg import _core

W = 0.2


def _brute(w, a, b, T, r, z, nth=256, ns=96):
    """(1/2pi) int dtheta int_0^1 ds N exp(-|x - a - s (b - a)|^2 / 2w^2) R(theta) T R(theta)^T."""
    N = (2 * np.pi * w * w) ** -1.5
    th = 2 * np.pi * np.arange(nth) / nth  # periodic trapezoid: spectrally accurate
    s, ws = np.polynomial.legendre.leggauss(ns)
    s, ws = 0.5 * (1 + s), 0.5 * ws
    pts = a + s[:, None] * (b - a)
    c, sn, o = np.cos(th), np.sin(th), np.zeros(nth)
    E = np.stack([np.stack([c, sn, o], -1), np.stack([-sn, c, o], -1), np.stack([o, o, o + 1], -1)], 1)
    out = np.zeros((len(r), len(z), 3, 3))
    for ia, rr in enumerate(r):
        for ib, zz in enumerate(z):
            X = np.stack([rr * c, rr * sn, np.full(nth, zz)], -1)
            d2 = ((X[:, None, :] - pts[None]) ** 2).sum(-1)
            psi = (N * np.exp(-d2 / (2 * w * w))) @ ws
            out[ia, ib] = np.einsum("t,tka,ab,tlb->kl", psi, E, T, E) / nth
    return out


def test_bessel_table():
    from scipy.special import i0e, i1e
    x = np.concatenate([np.linspace(0, 40, 20001), np.geomspace(1e-8, 1e8, 4001)])
    out = np.zeros((len(x), 3))
    _core.bessel_ie_table(x, out)
    ref = np.stack([i0e(x), i1e(x), np.where(x > 0, i1e(x) / np.maximum(x, 1e-300), 0.5)], 1)
    assert np.abs(out[:, 0] / ref[:, 0] - 1).max() < 1e-8
    assert np.abs(out[:, 2] / ref[:, 2] - 1).max() < 1e-8
    assert np.abs(out[:, 1] - ref[:, 1]).max() < 3e-8 * np.abs(ref[:, 1]).max()


@pytest.mark.parametrize("case", range(6))
def test_pointwise_vs_brute_force(case):
    rng = np.random.default_rng(100 + case)
    length = [0.3, 1.0, 2.0, 2.7, 4.0, 1.5][case] * W
    a = rng.uniform(-0.3, 0.3, 3) * (0.1 if case % 2 == 0 else 1.0)  # even cases: on / near the axis
    d = rng.normal(size=3)
    b = a + length * d / np.linalg.norm(d)
    T = np.outer(rng.normal(size=3), a - b)
    g = cg.AxisymmetricGrid.from_spacing(2.0, -1.8, 1.8, W / 2)
    acc = np.zeros((g.shape[0] * g.shape[1], 9))
    _core.deposit_segments_rz_ring(*g._core_args(), W, a[None], b[None], T.reshape(1, 9), acc)
    acc = acc.reshape(*g.shape, 3, 3)
    ra = np.hypot(*a[:2])
    ir = np.unique(np.searchsorted(g.r, [0, ra, ra + 0.5 * W, ra + 1.3 * W]).clip(0, g.shape[0] - 1))
    iz = np.unique(np.searchsorted(g.z, [a[2] - W, a[2], b[2], a[2] + 0.7 * W]).clip(0, g.shape[1] - 1))
    ref = _brute(W, a, b, T, g.r[ir], g.z[iz])
    assert np.abs(acc[np.ix_(ir, iz)] - ref).max() < 1e-6 * np.abs(acc).max()


def test_totals_exact():
    rng = np.random.default_rng(11)
    n, nc = 40, 60
    pos = rng.uniform(-0.6, 0.6, (n, 3))
    pos[:3, :2] = [[0, 0], [0.01, 0.0], [0.0, -0.05]]
    i = rng.integers(0, n, nc)
    j = (i + 1 + rng.integers(0, n - 1, nc)) % n
    f = rng.normal(size=(nc, 3))
    cp = 0.5 * (pos[i] + pos[j]) + 0.05 * rng.normal(size=(nc, 3))
    ext = 0.6 + 6.5 * W
    g = cg.AxisymmetricGrid.from_spacing(ext * np.sqrt(2), -ext, ext, W / 4)
    k = cg.Kernel("gaussian", W, 4.0)
    fl = cg.CoarseGraining(g, k, rz_contact_method="ring").compute(
        pos, np.zeros((n, 3)), np.ones(n), np.ones(n), contacts=cg.Contacts(i, j, f, cp))
    S = fl.integrate("contact_stress")
    Fr = np.einsum("ca,cb->ab", f, pos[i] - pos[j])
    s = np.abs(Fr).max()
    assert abs(S[2, 2] - Fr[2, 2]) < 1e-6 * s
    assert abs(S[0, 0] + S[1, 1] - Fr[0, 0] - Fr[1, 1]) < 1e-6 * s
    assert abs(np.trace(S) - np.trace(Fr)) < 1e-6 * s


def test_close_to_truncated_quadrature():
    """The untruncated kernel differs from the truncated one (c = 4) by its normalisation (1.1e-3) and the
    tail beyond r_c (< 3.4e-4 of the peak): pointwise the two methods agree to ~2e-3 of the maximum."""
    rng = np.random.default_rng(2)
    n = 12
    pos = rng.uniform(-0.4, 0.4, (n, 3))
    pos[0, :2] = 0.0
    i = np.arange(n - 1)
    j = i + 1
    f = rng.normal(size=(n - 1, 3))
    cp = 0.5 * (pos[i] + pos[j]) + 0.03 * rng.normal(size=(n - 1, 3))
    g = cg.AxisymmetricGrid.from_spacing(1.8, -1.6, 1.6, W / 2)
    k = cg.Kernel("gaussian", W, 4.0)
    args = (pos, np.zeros((n, 3)), np.ones(n), np.ones(n))
    ring = cg.CoarseGraining(g, k, rz_contact_method="ring").compute(*args, contacts=cg.Contacts(i, j, f, cp))
    quad = cg.CoarseGraining(g, k, segment_points_per_width=4.0).compute(*args, contacts=cg.Contacts(i, j, f, cp))
    err = np.abs(ring.contact_stress - quad.contact_stress).max() / np.abs(quad.contact_stress).max()
    assert err < 3e-3


def test_deterministic_and_thread_independent():
    rng = np.random.default_rng(5)
    a = rng.uniform(-0.5, 0.5, (300, 3))
    b = a + 0.2 * rng.normal(size=(300, 3))
    T = rng.normal(size=(300, 9))
    g = cg.AxisymmetricGrid(1.5, -1.5, 1.5, (15, 30))
    outs = []
    for nt in (2, 2, 1):
        acc = np.zeros((g.shape[0] * g.shape[1], 9))
        _core.deposit_segments_rz_ring(*g._core_args(), W, a, b, T, acc, nthreads=nt)
        outs.append(acc)
    assert np.array_equal(outs[0], outs[1])
    assert np.abs(outs[0] - outs[2]).max() < 1e-13 * np.abs(outs[2]).max()


def test_ring_needs_gaussian():
    g = cg.AxisymmetricGrid(1.0, -1.0, 1.0, (4, 8))
    with pytest.raises(ValueError):
        cg.CoarseGraining(g, cg.Kernel("lucy", W, 4.0), rz_contact_method="ring")
    with pytest.raises(ValueError):
        cg.CoarseGraining(g, cg.Kernel("gaussian", W, 4.0), rz_contact_method="nope")
