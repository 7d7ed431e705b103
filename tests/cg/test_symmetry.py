"""Lattices, orientation tensors, symmetries, and (r, z) = azimuthal average of the 3D fields."""
import numpy as np
import pytest

import cg
import oracle


def _lattice(kind, n=4, d=1.0):
    base = np.array([[0, 0, 0]]) if kind == "sc" else np.array(
        [[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    a = d if kind == "sc" else d * np.sqrt(2)
    cells = np.array([[x, y, z] for x in range(n) for y in range(n) for z in range(n)])
    pos = ((cells[:, None, :] + base[None]) * a).reshape(-1, 3) + 0.123
    return pos, n * a


@pytest.mark.parametrize("kind,kernel,wd,lo,hi", [
    ("sc", "gaussian", 0.5, 2e-2, 6e-2),     # w/d = 0.5: the lattice ripple is visible (~4e-2)
    ("sc", "gaussian", 0.75, 0.0, 3e-4),
    ("fcc", "gaussian", 0.75, 0.0, 5e-4),
    ("sc", "shifted_gaussian", 1.5, 0.0, 3e-5),
    ("fcc", "lucy", 1.5, 0.0, 1e-3),
])
def test_periodic_lattice_packing_fraction(kind, kernel, wd, lo, hi):
    d = 1.0
    pos, L = _lattice(kind)
    n = len(pos)
    vol = np.full(n, np.pi * d ** 3 / 6)
    target = n * vol[0] / L ** 3  # pi/6 (SC), pi/(3 sqrt 2) (FCC)
    g = cg.CartesianGrid((0, 0, 0), (L,) * 3, (20, 20, 20), periodic=True)
    fl = cg.CoarseGraining(g, cg.Kernel(kernel, wd * d, 4.0)).compute(pos, np.zeros((n, 3)), np.ones(n), vol)
    err = np.abs(fl.packing_fraction / target - 1).max()
    assert lo <= err < hi


def test_isotropic_and_aligned_orientation():
    g = cg.CartesianGrid((-1,) * 3, (1,) * 3, (10, 10, 10))
    k = cg.Kernel("gaussian", 0.3, 4.0)
    pos = np.zeros((3, 3))
    fl = cg.CoarseGraining(g, k).compute(pos, np.zeros((3, 3)), np.ones(3), np.ones(3), orientations=np.eye(3))
    m = fl.mask
    assert m.sum() > 100
    assert np.abs(fl.orientation[m] - np.eye(3) / 3).max() < 1e-15
    # icosahedral directions (6 axes) at scattered positions with equal weight at every node: use one point
    phi_g = (1 + 5 ** 0.5) / 2
    ax = np.array([[0, 1, phi_g], [0, -1, phi_g], [1, phi_g, 0], [-1, phi_g, 0], [phi_g, 0, 1], [-phi_g, 0, 1]])
    fl = cg.CoarseGraining(g, k).compute(np.zeros((6, 3)), np.zeros((6, 3)), np.ones(6), np.ones(6), orientations=ax)
    assert np.abs(fl.orientation[m] - np.eye(3) / 3).max() < 1e-14
    # aligned rods anywhere: O = n n
    rng = np.random.default_rng(0)
    nn = np.array([1.0, 2.0, -2.0]) / 3
    pos = rng.uniform(-0.5, 0.5, (30, 3))
    axes = np.where(rng.random(30)[:, None] < 0.5, 1, -1) * nn  # sign of the axis does not matter
    for grid in (g, cg.AxisymmetricGrid(1.0, -1.0, 1.0, (10, 20))):
        fl = cg.CoarseGraining(grid, k).compute(pos, np.zeros((30, 3)), rng.uniform(1, 2, 30), np.ones(30),
                                                orientations=axes)
        if grid is g:
            assert np.abs(fl.orientation[fl.mask] - np.outer(nn, nn)).max() < 1e-14
        assert np.abs(np.trace(fl.orientation, axis1=-2, axis2=-1)[fl.mask] - 1).max() < 1e-14


def _random(rng, n=25, nc=20):
    pos = rng.uniform(-0.5, 0.5, (n, 3))
    vel = rng.normal(size=(n, 3))
    m = rng.uniform(1, 2, n)
    vol = rng.uniform(0.1, 0.2, n)
    ori = rng.normal(size=(n, 3))
    i = rng.integers(0, n, nc)
    j = (i + 1 + rng.integers(0, n - 1, nc)) % n
    f = rng.normal(size=(nc, 3))
    cp = 0.5 * (pos[i] + pos[j])
    return pos, vel, m, vol, ori, i, j, f, cp


def _all(fl):
    return {k: getattr(fl, k) for k in ("density", "packing_fraction", "momentum", "velocity", "orientation",
                                        "contact_stress", "kinetic_stress", "shear_rate")}


def test_rotation_translation_permutation_boost():
    rng = np.random.default_rng(9)
    pos, vel, m, vol, ori, i, j, f, cp = _random(rng)
    k = cg.Kernel("gaussian", 0.2, 4.0)
    g = cg.CartesianGrid((-1.5,) * 3, (1.5,) * 3, (24, 24, 24))  # symmetric: maps onto itself
    cgc = cg.CoarseGraining(g, k)
    ref = cgc.compute(pos, vel, m, vol, ori, cg.Contacts(i, j, f, cp))
    scale = {kk: np.abs(v).max() for kk, v in _all(ref).items()}
    # 90 degree rotation about z: (x, y, z) -> (-y, x, z); node (a, b, c) -> (n-1-b, a, c)
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    rot = cgc.compute(pos @ R.T, vel @ R.T, m, vol, ori @ R.T, cg.Contacts(i, j, f @ R.T, cp @ R.T))

    def remap(a):  # value at rotated node = value of the original at the preimage node
        return np.rot90(a, k=1, axes=(0, 1))

    for key, a in _all(ref).items():
        b = getattr(rot, key)
        if a.ndim == 3:
            expect = remap(a)
        elif a.ndim == 4:
            expect = remap(a) @ R.T
        else:
            expect = R @ remap(a) @ R.T
        assert np.abs(b - expect).max() < 1e-12 * scale[key], key
    # translation by whole cells
    sh = np.array([3, -2, 5]) * g.spacing
    tr = cgc.compute(pos + sh, vel, m, vol, ori, cg.Contacts(i, j, f, cp + sh))
    sl_ref = (slice(0, 21), slice(2, 24), slice(0, 19))  # tr[node + shift] = ref[node]
    sl_tr = (slice(3, 24), slice(0, 22), slice(5, 24))
    # compare on the overlap (supports stay well inside the grid)
    inner = (slice(1, -1),) * 3  # central differences at the ends of the overlap are one-sided in one copy
    for key, a in _all(ref).items():
        assert np.abs(getattr(tr, key)[sl_tr][inner] - a[sl_ref][inner]).max() < 1e-12 * scale[key], key
    # permutation of the grains (and of the contact list)
    p = rng.permutation(len(pos))
    inv = np.argsort(p)
    q = rng.permutation(len(i))
    per = cgc.compute(pos[p], vel[p], m[p], vol[p], ori[p], cg.Contacts(inv[i][q], inv[j][q], f[q], cp[q]))
    for key, a in _all(ref).items():
        assert np.abs(getattr(per, key) - a).max() < 1e-12 * scale[key], key
    # Galilean boost: V shifts, rho / stresses / shear rate do not change
    U = np.array([50.0, -20.0, 100.0])
    bo = cgc.compute(pos, vel + U, m, vol, ori, cg.Contacts(i, j, f, cp))
    msk = ref.mask
    assert np.abs(bo.velocity[msk] - ref.velocity[msk] - U).max() < 1e-11 * np.abs(U).max()
    assert np.abs(bo.kinetic_stress - ref.kinetic_stress).max() < 1e-10 * scale["kinetic_stress"]
    assert np.abs(bo.contact_stress - ref.contact_stress).max() == 0.0
    assert np.abs(bo.shear_rate - ref.shear_rate).max() < 1e-9 * scale["shear_rate"]
    # (r, z): a boost along the axis leaves the kinetic stress unchanged too
    gr = cg.AxisymmetricGrid(1.5, -1.5, 1.5, (12, 24))
    a = cg.CoarseGraining(gr, k).compute(pos, vel, m, vol)
    b = cg.CoarseGraining(gr, k).compute(pos, vel + np.array([0, 0, 100.0]), m, vol)
    assert np.abs(a.kinetic_stress - b.kinetic_stress).max() < 1e-10 * np.abs(a.kinetic_stress).max()


def test_rz_invariant_under_rotation_about_axis():
    rng = np.random.default_rng(10)
    pos, vel, m, vol, ori, i, j, f, cp = _random(rng)
    k = cg.Kernel("gaussian", 0.2, 4.0)
    gr = cg.AxisymmetricGrid(1.5, -1.5, 1.5, (12, 24))
    cgc = cg.CoarseGraining(gr, k)
    ref = cgc.compute(pos, vel, m, vol, ori, cg.Contacts(i, j, f, cp))
    t = 0.7
    R = np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1.0]])
    rot = cgc.compute(pos @ R.T, vel @ R.T, m, vol, ori @ R.T, cg.Contacts(i, j, f @ R.T, cp @ R.T))
    for key, a in _all(ref).items():
        assert np.abs(getattr(rot, key) - a).max() < 1e-12 * np.abs(a).max(), key


def _azimuthal_average_3d(name, w, r, z, pos, vel, m, segs, nth=20000):
    th = (np.arange(nth) + 0.5) * 2 * np.pi / nth
    rho = np.zeros((len(r), len(z)))
    P = np.zeros((len(r), len(z), 3))
    S = np.zeros((len(r), len(z), 3, 3))
    for a, rr in enumerate(r):
        er = np.stack([np.cos(th), np.sin(th), 0 * th], -1)
        et = np.stack([-np.sin(th), np.cos(th), 0 * th], -1)
        ez = np.broadcast_to([0.0, 0.0, 1.0], er.shape)
        E = np.stack([er, et, ez], 1)  # (nth, 3 local, 3 cart)
        for b, zz in enumerate(z):
            X = np.stack([rr * np.cos(th), rr * np.sin(th), np.full(nth, zz)], -1)
            W = np.stack([oracle.phi(name, w, 4 * w, ((X - p) ** 2).sum(-1)) for p in pos])
            rho[a, b] = (m @ W).mean()
            Pc = np.einsum("i,ia,it->ta", m, vel, W)
            P[a, b] = np.einsum("tka,ta->tk", E, Pc).mean(0)
            Sc = np.zeros((nth, 3, 3))
            for (p0, p1, f) in segs:
                Sc += oracle.psi(name, w, 4 * w, p0, p1, X)[:, None, None] * np.outer(f, p0 - p1)
            S[a, b] = np.einsum("tka,tab,tlb->tkl", E, Sc, E).mean(0)
    return rho, P, S


@pytest.mark.parametrize("name", ["gaussian", "lucy"])
def test_rz_equals_azimuthal_average_of_3d(name):
    """Including r < w: grains on and near the axis."""
    rng = np.random.default_rng(12)
    w = 0.2
    pos = np.array([[0.0, 0.0, 0.05], [0.07, -0.05, -0.1], [0.3, 0.2, 0.1], [-0.5, 0.1, 0.0]])
    vel = rng.normal(size=(4, 3))
    m = np.array([1.0, 1.5, 2.0, 1.2])
    segs = [(pos[0], pos[1], rng.normal(size=3)), (pos[1], pos[2], rng.normal(size=3))]
    gr = cg.AxisymmetricGrid(1.2, -0.6, 0.6, (12, 6))
    r = gr.r[[0, 1, 2, 4, 7]]  # includes r = w/4 ... 1.5 w
    z = gr.z[[1, 3]]
    fl = cg.CoarseGraining(gr, cg.Kernel(name, w, 4.0), segment_points_per_width=3).compute(
        pos, vel, m, np.ones(4), contacts=cg.Contacts([0, 1], [1, 2], [s[2] for s in segs]))
    rho, P, S = _azimuthal_average_3d(name, w, r, z, pos, vel, m, segs)
    ir = [0, 1, 2, 4, 7]
    iz = [1, 3]
    got_rho = fl.density[np.ix_(ir, iz)]
    got_P = fl.momentum[np.ix_(ir, iz)]
    got_S = fl.contact_stress[np.ix_(ir, iz)]
    assert np.abs(got_rho - rho).max() < 1e-6 * np.abs(rho).max()
    assert np.abs(got_P - P).max() < 1e-6 * np.abs(P).max()
    # contact stress: Gauss-Legendre along each segment (3 points per width) of the exact average
    assert np.abs(got_S - S).max() < 2e-3 * np.abs(S).max()
    # the 1D-Gaussian / 2 pi r shortcut is far off near the axis (guards against regressions to it)
    if name == "gaussian":
        r0 = r[0]
        short = sum(mm * np.exp(-((r0 - np.hypot(*p[:2])) ** 2 + (z[0] - p[2]) ** 2) / (2 * w * w))
                    / (2 * np.pi * w * w) / (2 * np.pi * r0) for mm, p in zip(m, pos))
        assert abs(short / rho[0, 0] - 1) > 0.1
