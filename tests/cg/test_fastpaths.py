"""The vectorised paths of the native core against the NumPy oracle (brute force).

(r, z) grids: rows of the cutoff circle longer than one vector block (several blocks, masked lanes past the
row end), rows clipped by the grid's z ends, points on and near the axis (theta rule), all kernels, scalars,
vectors and tensors, points and segments, 1 vs 2 threads.  Cartesian density (one quantity, Gaussian:
the branch-free column path): periodic windows that wrap once, windows wider than the grid (general path).
"""
import numpy as np
import pytest

import cg
import oracle
from cg import _core

KERNELS = ["gaussian", "shifted_gaussian", "lucy"]


def _close(a, b, rtol=1e-12):
    err = np.abs(np.asarray(a) - np.asarray(b)).max() / max(np.abs(b).max(), 1e-300)
    assert err < rtol, f"max error {err:.3e} (relative to max |oracle|)"


def _rz_points(rng, n):
    """Points on the axis, near it, mid-radius and near both z ends of the grid below."""
    pos = np.concatenate([rng.uniform(-0.9, 0.9, (n, 3)), [[0.0, 0.0, 0.3], [0.01, -0.02, -0.2]],
                          [[0.3, 0.4, 1.25], [-0.5, 0.1, -1.15], [0.05, 0.0, 1.3]]])
    return pos


@pytest.mark.parametrize("name", KERNELS)
def test_rz_points_match_oracle_on_long_rows(name):
    rng = np.random.default_rng(21)
    pos = _rz_points(rng, 6)
    n = len(pos)
    w = 0.25
    g = cg.AxisymmetricGrid(1.6, -1.4, 1.4, (24, 60))  # dz = w/5.4: rows of up to 2 r_c/dz + 1 = 44 nodes
    vec = rng.normal(size=(n, 3))
    ten = rng.normal(size=(n, 9))
    nodes = g.shape[0] * g.shape[1]
    out_s, out_v, out_t = np.zeros((nodes, 1)), np.zeros((nodes, 1, 3)), np.zeros((nodes, 1, 9))
    _core.deposit_points_rz(*g._core_args(), *cg.Kernel(name, w, 4.0)._args(), pos, np.ones((n, 1)),
                            np.ascontiguousarray(vec[:, None, :]), np.ascontiguousarray(ten[:, None, :]),
                            out_s, out_v, out_t, 16, 2)
    s = np.zeros(g.shape)
    v = np.zeros(g.shape + (3,))
    t = np.zeros(g.shape + (3, 3))
    for p in range(n):
        d = oracle.rz_deposit(name, w, 4 * w, g.r, g.z, pos[p], vec=vec[p], ten=ten[p].reshape(3, 3))
        s += d["s"]
        v += d["v"]
        t += d["t"]
    _close(out_s.reshape(g.shape), s)
    _close(out_v.reshape(g.shape + (3,)), v)
    _close(out_t.reshape(g.shape + (3, 3)), t)


@pytest.mark.parametrize("name", KERNELS)
def test_rz_segments_match_oracle_and_threads(name):
    rng = np.random.default_rng(22)
    a = _rz_points(rng, 5)
    b = a + 0.4 * rng.normal(size=a.shape)
    T = rng.normal(size=(len(a), 9))
    w = 0.25
    g = cg.AxisymmetricGrid(1.6, -1.4, 1.4, (24, 60))
    k = cg.Kernel(name, w, 4.0)
    outs = []
    for nt in (1, 2, 2):
        acc = np.zeros((g.shape[0] * g.shape[1], 1, 9))
        _core.deposit_segments_rz(*g._core_args(), *k._args(), a, b, np.ascontiguousarray(T[:, None, :]), acc,
                                  16, 1.5, nt)
        outs.append(acc.reshape(g.shape + (3, 3)))
    ref = np.zeros(g.shape + (3, 3))
    for s in range(len(a)):
        for x, wt in oracle.segment_points(w, a[s], b[s]):
            ref += wt * oracle.rz_deposit(name, w, 4 * w, g.r, g.z, x, ten=T[s].reshape(3, 3))["t"]
    _close(outs[0], ref)
    _close(outs[1], outs[0], 1e-13)
    assert np.array_equal(outs[1], outs[2])


def _periodic_density(pos, n, w, rc, L=1.0):
    """Brute-force periodic Gaussian density on an n^3 grid of the box [0, L)^3: all images within r_c."""
    h = L / n
    x = (np.arange(n) + 0.5) * h
    X = np.stack(np.meshgrid(x, x, x, indexing="ij"), -1)
    out = np.zeros((n, n, n))
    m = int(np.ceil(rc / L))
    shifts = np.arange(-m, m + 1) * L
    for p in pos:
        for sx in shifts:
            for sy in shifts:
                for sz in shifts:
                    out += oracle.phi("gaussian", w, rc, ((X - p - (sx, sy, sz)) ** 2).sum(-1))
    return out


@pytest.mark.parametrize("n, w", [(16, 1 / 16), (6, 0.2)])  # windows that wrap once; wider than the grid
def test_periodic_density_matches_oracle(n, w):
    rng = np.random.default_rng(23)
    pos = np.concatenate([rng.random((30, 3)), [[0.01, 0.5, 0.99], [0.999, 0.001, 0.5]]])
    h = 1.0 / n
    out = np.zeros(n ** 3)
    _core.deposit_points_cart((0.0, 0.0, 0.0), (h, h, h), (n, n, n), (True, True, True), 0, w, 4 * w, pos,
                              np.ones((len(pos), 1)), out, None, 2)
    _close(out.reshape(n, n, n), _periodic_density(pos, n, w, 4 * w))
