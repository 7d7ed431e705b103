"""Space integrals of additive fields equal the particle totals.

Why these grids: the grid must cover every particle's support (positions +- cutoff), and the quadrature
error of the grid sum must be far below the tolerance.  A smooth kernel sampled on a uniform grid is
integrated spectrally; what limits the sum is the kernel's behaviour at the cutoff: the paper's hard-cut
Gaussian (c = 4) jumps by e^-8 phi(0) there and its lattice sums err by ~1e-6..1e-5 per grain at h = w/4
(checked below at a tolerance derived from that), whereas with c = 6 (jump e^-18) the error at h = w/4 is
~1e-8 per grain, so 1e-6 is a meaningful check of normalisation, windows, weights and the (r, z)
quadrature (midpoint in r with the Euler-Maclaurin axis corrections of AxisymmetricGrid.weights).
"""
import numpy as np
import pytest

import cg

W = 0.2


def _system(rng, n=40, nc=60, spread=0.6):
    pos = rng.uniform(-spread, spread, (n, 3))
    pos[:3, :2] = [[0, 0], [0.01, 0.0], [0.0, -0.05]]  # grains on / near the axis
    vel = rng.normal(size=(n, 3)) + np.array([0.3, -0.2, 1.0])
    m = rng.uniform(0.5, 2.0, n)
    vol = rng.uniform(0.1, 0.3, n)
    i = rng.integers(0, n, nc)
    j = (i + 1 + rng.integers(0, n - 1, nc)) % n
    f = rng.normal(size=(nc, 3))
    cp = 0.5 * (pos[i] + pos[j]) + 0.05 * rng.normal(size=(nc, 3))
    return pos, vel, m, vol, i, j, f, cp


def _grids(c, h):
    ext = 0.6 + c * W + h
    cart = cg.CartesianGrid.from_spacing((-ext,) * 3, (ext,) * 3, h)
    rz = cg.AxisymmetricGrid.from_spacing(ext * np.sqrt(2), -ext, ext, h)
    return cart, rz


def _rel(a, b, scale=None):
    a, b = np.asarray(a, float), np.asarray(b, float)
    s = np.abs(b).max() if scale is None else scale
    return np.abs(a - b).max() / s


@pytest.mark.parametrize("name,c,h,tol", [pytest.param("gaussian", 6.0, W / 4, 1e-6, marks=pytest.mark.slow),
                                          pytest.param("shifted_gaussian", 6.0, W / 4, 1e-6, marks=pytest.mark.slow),
                                          pytest.param("lucy", 4.0, W / 6, 1e-6, marks=pytest.mark.slow),
                                          ("gaussian", 4.0, W / 4, 3e-5)])
def test_totals(name, c, h, tol):
    rng = np.random.default_rng(11)
    pos, vel, m, vol, i, j, f, cp = _system(rng)
    k = cg.Kernel(name, W, c)
    cart, rz = _grids(c, h)
    M = m.sum()
    Pm = (m[:, None] * vel).sum(0)
    Vt = vol.sum()
    Fr = np.einsum("ca,cb->ab", f, pos[i] - pos[j])
    for g in (cart, rz):
        fl = cg.CoarseGraining(g, k).compute(pos, vel, m, vol, contacts=cg.Contacts(i, j, f, cp))
        assert _rel(fl.integrate("density"), M) < tol
        assert _rel(fl.integrate("packing_fraction"), Vt) < tol
        S = fl.integrate("contact_stress")
        if g is cart:
            assert _rel(fl.integrate("momentum"), Pm, np.abs(m[:, None] * vel).sum()) < tol
            assert _rel(S, Fr, np.abs(Fr).max()) < tol
        else:
            # cylindrical components: z, and the invariants rr + tt and the trace
            Pz = fl.integrate("momentum")[2]
            assert _rel(Pz, Pm[2], np.abs(m * vel[:, 2]).sum()) < tol
            assert _rel(S[2, 2], Fr[2, 2], np.abs(Fr).max()) < tol
            assert _rel(S[0, 0] + S[1, 1], Fr[0, 0] + Fr[1, 1], np.abs(Fr).max()) < tol
            assert _rel(np.trace(S), np.trace(Fr), np.abs(Fr).max()) < tol


def test_axis_correction_matters():
    """The plain midpoint sum 2 pi sum rho r dr dz misses ~dr^2 rho(0)/24 for grains on the axis; the
    corrected weights do not (and both agree far from the axis)."""
    k = cg.Kernel("gaussian", W, 6.0)
    g = cg.AxisymmetricGrid.from_spacing(2.2, -1.3, 1.3, W / 2)
    for x, plain_bad in (([0.0, 0.0, 0.0], True), ([0.9, 0.0, 0.0], False)):
        fl = cg.CoarseGraining(g, k).compute(np.array([x]), np.zeros((1, 3)), [1.0], [1.0])
        corr = g.integrate(fl.density)
        plain = g.integrate(fl.density, corrected=False)
        assert abs(corr - 1) < 1e-5
        assert (abs(plain - 1) > 1e-3) == plain_bad


def test_wall_force_density_total():
    rng = np.random.default_rng(2)
    pos = rng.uniform(-0.3, 0.3, (5, 3))
    fw = rng.normal(size=(5, 3))
    cpt = pos + 0.1 * rng.normal(size=(5, 3))
    k = cg.Kernel("gaussian", W, 6.0)
    cart, rz = _grids(6.0, W / 4)
    walls = cg.WallContacts(np.arange(5), fw, cpt)
    fl = cg.CoarseGraining(cart, k).compute(pos, np.zeros((5, 3)), np.ones(5), np.ones(5), wall_contacts=walls)
    assert _rel(fl.integrate("wall_force_density"), fw.sum(0), np.abs(fw).sum()) < 1e-6
    Fr = np.einsum("ca,cb->ab", fw, pos - cpt)
    assert _rel(fl.integrate("contact_stress"), Fr) < 1e-6
    fr = cg.CoarseGraining(rz, k).compute(pos, np.zeros((5, 3)), np.ones(5), np.ones(5), wall_contacts=walls)
    assert _rel(fr.integrate("wall_force_density")[2], fw[:, 2].sum(), np.abs(fw).sum()) < 1e-6


def test_grain_contact_path_keeps_totals():
    """contact_path="grain" (fast Love-Weber smearing at the grain centres) keeps the space integrals."""
    rng = np.random.default_rng(13)
    pos, vel, m, vol, i, j, f, cp = _system(rng, n=20, nc=25)
    k = cg.Kernel("gaussian", W, 6.0)
    Fr = np.einsum("ca,cb->ab", f, pos[i] - pos[j])
    cart, rz = _grids(6.0, W / 4)
    for cpt in (cp, None):
        for g in (cart, rz):
            fl = cg.CoarseGraining(g, k, contact_path="grain").compute(pos, vel, m, vol,
                                                                       contacts=cg.Contacts(i, j, f, cpt))
            S = fl.integrate("contact_stress")
            assert _rel(np.trace(S), np.trace(Fr), np.abs(Fr).max()) < 1e-6
            if g is cart:
                assert _rel(S, Fr, np.abs(Fr).max()) < 1e-6
