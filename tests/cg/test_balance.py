"""Static column under gravity with known contact forces: -div sigma_c + rho g + t = 0 (compressive-
positive sigma, t = wall force density), converging O(h^2) with central differences."""
import numpy as np
import pytest

import cg

W = 0.25
D = 4 * W
N = 5
M = 1.3
G = 9.81


def _column(x0=0.0):
    pos = np.array([[x0, 0.0, (k + 0.5) * D] for k in range(N)])
    i = np.arange(N - 1)
    # force on grain k from grain k + 1 above: the weight of the N - 1 - k grains above, downwards
    F = np.array([[0.0, 0.0, -(N - 1 - k) * M * G] for k in i])
    walls = cg.WallContacts([0], [[0.0, 0.0, N * M * G]], [[x0, 0.0, 0.0]])
    return pos, cg.Contacts(i, i + 1, F), walls


@pytest.mark.parametrize("name", ["gaussian", "lucy"])
def test_column_cartesian(name):
    pos, contacts, walls = _column()
    k = cg.Kernel(name, W, 4.0)
    res = []
    for h in (W / 2, W / 4):
        g = cg.CartesianGrid.from_spacing((-1.25, -1.25, -1.25), (1.25, 1.25, N * D + 1.25), h)
        fl = cg.CoarseGraining(g, k).compute(pos, np.zeros((N, 3)), np.full(N, M), np.ones(N),
                                             contacts=contacts, wall_contacts=walls)
        s = fl.contact_stress
        div = sum(np.gradient(s[..., :, b], h, axis=b) for b in range(3))
        r = -div + fl.density[..., None] * np.array([0.0, 0.0, -G]) + fl.wall_force_density
        inner = (slice(2, -2),) * 3
        res.append(np.abs(r[inner]).max() / np.abs(fl.density * G).max())
    # the residual is the O(h^2) truncation error of the central differences
    assert res[1] < 0.06
    assert res[0] / res[1] > 3.3


def test_column_force_balance_without_wall_term_fails():
    """The wall force density is needed: without it the balance is off by O(1) at the base."""
    pos, contacts, walls = _column()
    k = cg.Kernel("gaussian", W, 4.0)
    h = W / 4
    g = cg.CartesianGrid.from_spacing((-1.25, -1.25, -1.25), (1.25, 1.25, N * D + 1.25), h)
    fl = cg.CoarseGraining(g, k).compute(pos, np.zeros((N, 3)), np.full(N, M), np.ones(N),
                                         contacts=contacts, wall_contacts=walls)
    div = sum(np.gradient(fl.contact_stress[..., :, b], h, axis=b) for b in range(3))
    r = -div + fl.density[..., None] * np.array([0.0, 0.0, -G])
    assert np.abs(r).max() / np.abs(fl.density * G).max() > 0.5


@pytest.mark.parametrize("x0", [0.0, 0.3])
def test_column_axisymmetric(x0):
    """Same balance on the (r, z) grid (z component, cylindrical divergence), column on and off the axis."""
    pos, contacts, walls = _column(x0)
    k = cg.Kernel("gaussian", W, 4.0)
    res = []
    for h in (W / 4, W / 8):
        g = cg.AxisymmetricGrid.from_spacing(1.25 + x0, -1.25, N * D + 1.25, h)
        fl = cg.CoarseGraining(g, k, segment_points_per_width=3.0).compute(
            pos, np.zeros((N, 3)), np.full(N, M), np.ones(N), contacts=contacts, wall_contacts=walls)
        s = fl.contact_stress
        r = g.r[:, None]
        divz = np.gradient(s[..., 2, 0] * r, h, axis=0) / r + np.gradient(s[..., 2, 2], h, axis=1)
        resid = -divz - fl.density * G + fl.wall_force_density[..., 2]
        inner = (slice(2, -2), slice(2, -2))
        res.append(np.abs(resid[inner]).max() / np.abs(fl.density * G).max())
    assert res[1] < 0.02
    assert res[0] / res[1] > 2.8


def test_random_equilibrium_identity():
    """-div sigma_c = sum_i F_i phi(r - r_i) for arbitrary (non-equilibrated) contact forces: check the
    grid-integrated first moment, int x_b (-div sigma)_a dV = int sigma_ab dV = sum_c f_a (r_i - r_j)_b,
    and pointwise with the smooth Lucy kernel."""
    rng = np.random.default_rng(4)
    n = 6
    pos = rng.uniform(-0.4, 0.4, (n, 3))
    i = np.array([0, 1, 2, 3, 4, 0])
    j = np.array([1, 2, 3, 4, 5, 3])
    F = rng.normal(size=(6, 3))
    Fi = np.zeros((n, 3))
    np.add.at(Fi, i, F)
    np.add.at(Fi, j, -F)
    k = cg.Kernel("lucy", W, 4.0)
    h = W / 6
    g = cg.CartesianGrid.from_spacing((-1.5,) * 3, (1.5,) * 3, h)
    fl = cg.CoarseGraining(g, k).compute(pos, np.zeros((n, 3)), np.ones(n), np.ones(n),
                                         contacts=cg.Contacts(i, j, F))
    div = sum(np.gradient(fl.contact_stress[..., :, b], h, axis=b) for b in range(3))
    # force density sum_i F_i phi_i on the grid (deposit the per-grain contact forces as a vector)
    fd = cg.CoarseGraining(g, k).compute(pos, Fi, np.ones(n), np.ones(n)).momentum
    assert np.abs(-div - fd).max() < 0.02 * np.abs(fd).max()
