"""contact_path="grain" in one pass: the per-grain sums of the contact shares are deposited together with the
particle fields, and the result equals depositing every share on its own at its grain centre (the Love-Weber
smearing: f (x) (r_i - c) at r_i and f (x) (c - r_j) at r_j, half of f (x) (r_i - r_j) on each without contact
points, f_w (x) (r_i - c_w) at r_i for walls) to round-off, on Cartesian (also periodic, where the branch is
the minimum image) and (r, z) grids, with an absent grain (NaN position) whose shares are left out.  The other
fields do not change when the contact stress rides along."""
import numpy as np
import pytest

import cg
from cg import _core
from oracle import random_system


def _system(rng, n=30, nc=40):
    pos, vel, m, vol, ori, i, j, f, cp = random_system(rng, n, nc, box=0.6, cp_noise=0.05)
    pos[0, :2] = 0.0  # on the axis
    wi = rng.integers(0, n, 5)
    walls = cg.WallContacts(wi, rng.normal(size=(5, 3)), pos[wi] + 0.1 * rng.normal(size=(5, 3)))
    pos[7] = np.nan  # an absent grain: its shares are left out
    return (pos, vel, m, vol, ori), i, j, f, cp, walls


def _shares(pos, i, j, f, cp, walls, box=None):
    """(x, T) of every share on its own, at its grain centre."""
    ri, rj = pos[i], pos[j]
    if box is not None:  # minimum images of r_j and c nearest r_i
        rj = ri + (rj - ri) - box * np.round((rj - ri) / box)
        if cp is not None:
            cp = ri + (cp - ri) - box * np.round((cp - ri) / box)
    x, T = [], []
    if cp is None:
        half = 0.5 * (f[:, :, None] * (ri - rj)[:, None, :])
        x += [pos[i], pos[j]]
        T += [half, half]
    else:
        x += [pos[i], pos[j]]
        T += [f[:, :, None] * (ri - cp)[:, None, :], f[:, :, None] * (cp - rj)[:, None, :]]
    x.append(pos[walls.i])
    T.append(walls.force[:, :, None] * (pos[walls.i] - walls.contact_point)[:, None, :])
    x, T = np.concatenate(x), np.concatenate(T).reshape(-1, 9)
    ok = np.isfinite(T).all(axis=1) & np.isfinite(x).all(axis=1)
    return np.ascontiguousarray(x[ok]), np.ascontiguousarray(T[ok])


def _separate(g, k, x, T, ntheta=16):
    """The contact stress of the shares deposited one by one (the point kernel at each grain centre)."""
    if isinstance(g, cg.CartesianGrid):
        out = np.zeros((int(np.prod(g.shape)), 9))
        _core.deposit_points_cart(*g._core_args(), *k._args(), x, T, out, None, 1)
        return out.reshape(*g.shape, 3, 3)
    nodes = g.shape[0] * g.shape[1]
    n = len(x)
    out = np.zeros((nodes, 1, 9))
    _core.deposit_points_rz(*g._core_args(), *k._args(), x, np.zeros((n, 0)), np.zeros((n, 0, 3)),
                            np.ascontiguousarray(T[:, None, :]), np.zeros((nodes, 0)), np.zeros((nodes, 0, 3)), out,
                            ntheta, 1)
    return out.reshape(*g.shape, 3, 3)


GRIDS = {
    "xyz": cg.CartesianGrid((-1.0,) * 3, (1.0,) * 3, (20, 20, 20)),
    "xyz-periodic": cg.CartesianGrid((-1.0,) * 3, (1.0,) * 3, (20, 20, 20), periodic=(True, True, True)),
    "rz": cg.AxisymmetricGrid(1.5, -1.2, 1.2, (24, 48)),
}


@pytest.mark.parametrize("grid", list(GRIDS))
@pytest.mark.parametrize("with_points", [True, False])
def test_one_pass_equals_separate_shares(grid, with_points):
    rng = np.random.default_rng(21)
    args, i, j, f, cp, walls = _system(rng)
    cp = cp if with_points else None
    g = GRIDS[grid]
    k = cg.Kernel("gaussian", 0.12, 4.0)
    contacts = cg.Contacts(i, j, f, cp)
    fl = cg.CoarseGraining(g, k, nthreads=2, contact_path="grain").compute(*args, contacts=contacts,
                                                                           wall_contacts=walls)
    box = g.box if grid == "xyz-periodic" else None
    ref = _separate(g, k, *_shares(args[0], i, j, f, cp, walls, box))
    err = np.abs(fl.contact_stress - ref).max() / np.abs(ref).max()
    assert err < 1e-12, f"one pass vs separate shares: {err:.1e} of the max"
    # the particle fields are those of a frame without contacts
    bare = cg.CoarseGraining(g, k, nthreads=2, contact_path="grain").compute(*args)
    for key in ("density", "packing_fraction", "momentum", "orientation", "kinetic_stress"):
        a, b = getattr(fl, key), getattr(bare, key)
        assert np.abs(a - b).max() <= 1e-13 * np.abs(b).max(), key
