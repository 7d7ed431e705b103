"""Native core == NumPy oracle (brute force) to 1e-12 relative on random data."""
import numpy as np
import pytest

import cg
import oracle

KERNELS = ["gaussian", "shifted_gaussian", "lucy"]


def _close(a, b, rtol=1e-12):
    a, b = np.asarray(a), np.asarray(b)
    scale = max(np.abs(b).max(), 1e-300)
    err = np.abs(a - b).max() / scale
    assert err < rtol, f"max error {err:.3e} (relative to max |oracle|)"


@pytest.mark.parametrize("name", KERNELS)
def test_cartesian_matches_oracle(name):
    rng = np.random.default_rng(42)
    pos, vel, m, vol, ori, i, j, f, cp = oracle.random_system(rng)
    w = 0.3
    lower, upper, shape = (-1.6, -1.5, -1.7), (1.5, 1.6, 1.4), (14, 13, 15)
    walls = cg.WallContacts([0, 3], rng.normal(size=(2, 3)), rng.uniform(-1, 1, (2, 3)))
    k = cg.Kernel(name, w, 4.0)
    g = cg.CartesianGrid(lower, upper, shape)
    fl = cg.CoarseGraining(g, k).compute(pos, vel, m, vol, ori, cg.Contacts(i, j, f, cp), walls)
    segs = [(pos[a], cp[c], f[c]) for c, a in enumerate(i)] + [(cp[c], pos[b], f[c]) for c, b in enumerate(j)]
    segs += [(pos[a], walls.contact_point[c], walls.force[c]) for c, a in enumerate(walls.i)]
    ref = oracle.cart_fields(name, w, 4 * w, lower, upper, shape, pos, vel, m, vol, ori, segs,
                             list(zip(walls.contact_point, walls.force)))
    for key, val in ref.items():
        _close(getattr(fl, key), val)
    # straight branches when no contact point is given
    fl2 = cg.CoarseGraining(g, k).compute(pos, vel, m, vol, None, cg.Contacts(i, j, f))
    ref2 = oracle.cart_fields(name, w, 4 * w, lower, upper, shape, pos, vel, m, vol, None,
                              [(pos[a], pos[b], f[c]) for c, (a, b) in enumerate(zip(i, j))])
    _close(fl2.contact_stress, ref2["contact_stress"])


@pytest.mark.parametrize("name", KERNELS)
def test_psi_matches_oracle(name):
    rng = np.random.default_rng(3)
    k = cg.Kernel(name, 0.7, 4.0)
    for _ in range(20):
        a, b = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
        x = rng.uniform(-4, 4, (500, 3))
        _close(k.psi(a, b, x), oracle.psi(name, 0.7, 2.8, a, b, x))


@pytest.mark.parametrize("name", KERNELS)
def test_axisymmetric_matches_oracle(name):
    rng = np.random.default_rng(7)
    pos, vel, m, vol, ori, i, j, f, cp = oracle.random_system(rng, n=8, nc=5)
    pos[0, :2] = 0.0  # one grain exactly on the axis
    pos[1, :2] = [0.02, -0.01]
    w = 0.3
    g = cg.AxisymmetricGrid(1.9, -1.6, 1.5, (12, 14))
    k = cg.Kernel(name, w, 4.0)
    fl = cg.CoarseGraining(g, k, ntheta=16, ntheta_contacts=16).compute(pos, vel, m, vol, ori, cg.Contacts(i, j, f))
    r, z = g.r, g.z
    rho = np.zeros(g.shape)
    phi = np.zeros(g.shape)
    P = np.zeros(g.shape + (3,))
    On = np.zeros(g.shape + (3, 3))
    l = ori / np.linalg.norm(ori, axis=1, keepdims=True)
    for p in range(len(pos)):
        d = oracle.rz_deposit(name, w, 4 * w, r, z, pos[p], vec=vel[p], ten=np.outer(l[p], l[p]))
        rho += m[p] * d["s"]
        phi += vol[p] * d["s"]
        P += m[p] * d["v"]
        On += m[p] * d["t"]
    _close(fl.density, rho)
    _close(fl.packing_fraction, phi)
    _close(fl.momentum, P)
    mask = rho > 0
    O = np.zeros_like(On)
    O[mask] = On[mask] / rho[mask, None, None]
    _close(fl.orientation, O)
    sc = np.zeros(g.shape + (3, 3))
    for c in range(len(i)):
        T = np.outer(f[c], pos[i[c]] - pos[j[c]])
        for x, wt in oracle.segment_points(w, pos[i[c]], pos[j[c]]):
            sc += wt * oracle.rz_deposit(name, w, 4 * w, r, z, x, ten=T)["t"]
    _close(fl.contact_stress, sc)


def test_deterministic_for_fixed_threads():
    rng = np.random.default_rng(5)
    pos, vel, m, vol, ori, i, j, f, cp = oracle.random_system(rng, n=300, nc=200)
    g = cg.CartesianGrid((-1.5,) * 3, (1.5,) * 3, (20, 20, 20))
    k = cg.Kernel("gaussian", 0.2, 4.0)
    a = cg.CoarseGraining(g, k, nthreads=2).compute(pos, vel, m, vol, ori, cg.Contacts(i, j, f, cp))
    b = cg.CoarseGraining(g, k, nthreads=2).compute(pos, vel, m, vol, ori, cg.Contacts(i, j, f, cp))
    c = cg.CoarseGraining(g, k, nthreads=1).compute(pos, vel, m, vol, ori, cg.Contacts(i, j, f, cp))
    for key in ("density", "momentum", "contact_stress", "kinetic_stress", "orientation"):
        assert np.array_equal(getattr(a, key), getattr(b, key))
        _close(getattr(a, key), getattr(c, key), 1e-13)
    gr = cg.AxisymmetricGrid(1.5, -1.5, 1.5, (10, 20))
    a = cg.CoarseGraining(gr, k, nthreads=2).compute(pos, vel, m, vol, ori, cg.Contacts(i, j, f, cp))
    b = cg.CoarseGraining(gr, k, nthreads=2).compute(pos, vel, m, vol, ori, cg.Contacts(i, j, f, cp))
    for key in ("density", "momentum", "contact_stress", "kinetic_stress", "orientation"):
        assert np.array_equal(getattr(a, key), getattr(b, key))
