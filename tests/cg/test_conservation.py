"""Local mass conservation between frames and velocity gradients."""
import numpy as np
import pytest

import cg


def _residuals(name, dts, w=0.2, n=60):
    rng = np.random.default_rng(0)
    pos0 = rng.uniform(-0.5, 0.5, (n, 3))
    vel = rng.normal(size=(n, 3))
    m = rng.uniform(1, 2, n)
    g = cg.CartesianGrid.from_spacing((-1.4,) * 3, (1.4,) * 3, w / 3)
    c = cg.CoarseGraining(g, cg.Kernel(name, w, 4.0), gradient="analytic")
    a = c.compute(pos0, vel, m, np.ones(n))
    diva = np.trace(a.momentum_gradient, axis1=-2, axis2=-1)
    out = []
    for dt in dts:
        b = c.compute(pos0 + vel * dt, vel, m, np.ones(n))
        divb = np.trace(b.momentum_gradient, axis1=-2, axis2=-1)
        # d rho/dt + div P = 0 at the midpoint (trapezoid in time, exact kernel gradients in space)
        res = (b.density - a.density) / dt + 0.5 * (diva + divb)
        out.append(np.abs(res).max() / np.abs(diva).max())
    return np.array(out)


def test_mass_conservation_converges_with_continuous_kernel():
    r = _residuals("lucy", [0.02, 0.01, 0.005])
    assert np.all(r[:-1] / r[1:] > 3.5)  # O(dt^2)
    assert r[-1] < 1e-3
    r = _residuals("shifted_gaussian", [0.02, 0.01, 0.005])
    assert np.all(r[:-1] / r[1:] > 3.0)
    assert r[-1] < 2e-3


def test_mass_conservation_fails_with_hard_cut_gaussian():
    """The paper's truncated Gaussian jumps at the cutoff: when a node leaves/enters a grain's cutoff
    sphere during the step the residual is O(jump / dt) and does not converge."""
    r = _residuals("gaussian", [0.005, 0.0025, 0.00125])
    assert r.min() > 5e-3
    assert r[-1] > r[0]  # grows ~ 1/dt once the smooth O(dt^2) part is gone


@pytest.mark.parametrize("gradient", ["central", "analytic"])
def test_simple_shear_rate(gradient):
    """Lattice in simple shear v_x = gdot z: D_xz = gdot/2, |gamma_dot| = gdot in the bulk."""
    d, n, gdot = 1.0, 8, 0.7
    ax = (np.arange(n) + 0.5) * d
    pos = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), -1).reshape(-1, 3)
    vel = np.zeros_like(pos)
    vel[:, 0] = gdot * (pos[:, 2] - n * d / 2) + 3.0
    g = cg.CartesianGrid((0, 0, 0), (n * d,) * 3, (16, 16, 16), periodic=(True, True, False))
    fl = cg.CoarseGraining(g, cg.Kernel("gaussian", 0.75 * d, 4.0), gradient=gradient).compute(
        pos, vel, np.ones(len(pos)), np.ones(len(pos)))
    bulk = (slice(None), slice(None), slice(6, 10))
    # residual lattice ripple of the w = 0.75 d kernel
    assert np.abs(fl.shear_rate[bulk][..., 0, 2] - gdot / 2).max() < 5e-3 * gdot
    assert np.abs(fl.shear_rate_magnitude[bulk] - gdot).max() < 1e-2 * gdot
    assert np.abs(fl.shear_rate[bulk][..., 0, 0]).max() < 1e-3 * gdot


def test_axisymmetric_gradient_operator():
    """Cylindrical velocity gradient on prescribed smooth fields: rigid rotation about the axis has zero
    strain rate (V_theta/r cancels dV_theta/dr), uniaxial extension V = (-a r/2, 0, a z) gives
    D = diag(-a/2, -a/2, a) -- also in the first radial cell (mirror ghosts at the axis)."""
    from cg.compute import _cyl_velocity_gradient, _sym_dev_magnitude

    g = cg.AxisymmetricGrid(1.0, -1.0, 1.0, (10, 20))
    R, Z = np.meshgrid(g.r, g.z, indexing="ij")
    rho = np.full(g.shape, 2.0)
    om, a = 0.5, 0.3
    for V, Dexp in ((np.stack([0 * R, om * R, 0 * R], -1), np.zeros((3, 3))),
                    (np.stack([-a * R / 2, 0 * R, a * Z], -1), np.diag([-a / 2, -a / 2, a]))):
        L = _cyl_velocity_gradient(rho[..., None] * V, rho, V, g)
        D = 0.5 * (L + np.swapaxes(L, -1, -2))
        assert np.abs(D - Dexp).max() < 1e-12
        assert np.abs(_sym_dev_magnitude(D) - _sym_dev_magnitude(Dexp)).max() < 1e-12
