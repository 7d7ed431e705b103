"""The spherocylinder → superquadric mapping: volume exact, inertia errors as documented, conventions."""

from __future__ import annotations

import math

import pytest

from silowf.physics import rod_inertia, spherocylinder_volume
from silowf.engines.liggghts.superquadric import (DUMP_VARIABLES, QUAT_ALONG_X, X_TO_Z, beta, blockiness_for_volume,
                                 profile_radius, quat_mul, quat_rotate, silowf_quaternion,
                                 superquadric_inertia, superquadric_rod, superquadric_volume)


def _disc_integrals(a: float, r: float, n: float, rho: float = 1.0, steps: int = 20000):
    """Volume, I_axial, I_perp of the rod-like superquadric by summing discs (midpoint rule)."""
    V = i_ax = i_perp = 0.0
    dz = 2 * a / steps
    for k in range(steps):
        z = -a + (k + 0.5) * dz
        R = profile_radius(z, r, a, n)
        V += math.pi * R * R * dz
        i_ax += rho * math.pi * R ** 4 / 2 * dz
        i_perp += rho * math.pi * (R ** 4 / 4 + z * z * R * R) * dz
    return V, i_ax, i_perp


def test_beta_matches_known_values():
    assert beta(1, 1) == pytest.approx(1.0)
    assert beta(0.5, 0.5) == pytest.approx(math.pi)
    assert beta(2, 3) == pytest.approx(1 / 12)


def test_sphere_and_ellipsoid_limits():
    assert superquadric_volume(1, 1, 1, 2, 2) == pytest.approx(4 / 3 * math.pi)
    ixx, iyy, izz = superquadric_inertia(1, 2, 3, 2, 2, 1.0)
    m = 4 / 3 * math.pi * 6
    assert (ixx, iyy, izz) == pytest.approx((m * (4 + 9) / 5, m * (1 + 9) / 5, m * (1 + 4) / 5))
    assert blockiness_for_volume(1.0) == 2.0
    for mode in ("integer", "volume"):
        sq = superquadric_rod(2e-3, 2e-3, 1000.0, mode)
        assert sq.blockiness == (2.0, 2.0) and abs(sq.errors["inertia_perp"]) < 1e-12
        assert sq.engine_density == pytest.approx(1000.0)


@pytest.mark.parametrize("aspect", [1.5, 2.0, 3.0, 5.0, 10.0, 20.0])
def test_volume_mode_is_exact_and_closed_forms_match_integration(aspect):
    d, rho = 2.4e-3, 1120.0
    L = aspect * d
    sq = superquadric_rod(d, L, rho, mode="volume")
    assert sq.half_axes == (d / 2, d / 2, L / 2)          # same diameter and tip-to-tip length
    assert sq.blockiness[1] == 2.0 and sq.blockiness[0] > 2.0
    assert sq.volume == pytest.approx(spherocylinder_volume(d, L), rel=1e-12)
    assert sq.mass == pytest.approx(rho * spherocylinder_volume(d, L), rel=1e-12)
    V, i_ax, i_perp = _disc_integrals(L / 2, d / 2, sq.blockiness[0], rho)
    assert V == pytest.approx(sq.volume, rel=1e-5)
    assert i_ax == pytest.approx(sq.inertia[2], rel=1e-5)
    assert i_perp == pytest.approx(sq.inertia[0], rel=1e-5)
    assert sq.inertia[0] == pytest.approx(sq.inertia[1])


@pytest.mark.parametrize("aspect", [1.5, 2.0, 3.0, 4.0, 5.0, 10.0, 20.0])
def test_integer_mode_keeps_length_diameter_and_mass(aspect):
    d, rho = 2.4e-3, 1120.0
    L = aspect * d
    sq = superquadric_rod(d, L, rho)
    assert sq.mode == "integer" and sq.blockiness[0] == round(sq.blockiness[0]) and sq.blockiness[1] == 2.0
    assert sq.half_axes == (d / 2, d / 2, L / 2)
    assert sq.mass == pytest.approx(rho * spherocylinder_volume(d, L), rel=1e-12)
    assert sq.engine_density * superquadric_volume(*sq.half_axes, *sq.blockiness) == pytest.approx(sq.mass)
    assert abs(sq.errors["volume"]) < 0.037 and abs(sq.errors["mass"]) < 1e-12
    V, i_ax, i_perp = _disc_integrals(L / 2, d / 2, sq.blockiness[0], sq.engine_density)
    assert i_ax == pytest.approx(sq.inertia[2], rel=1e-5) and i_perp == pytest.approx(sq.inertia[0], rel=1e-5)


# the documented errors (docs/superquadric.md)
@pytest.mark.parametrize("mode,aspect,n,err_v,err_ax,err_perp", [
    ("integer", 2.0, 3.0, -0.0326, -0.0472, 0.0013), ("integer", 3.0, 4.0, -0.0167, -0.0365, 0.0127),
    ("integer", 5.0, 6.0, 0.0016, -0.0195, 0.0239), ("integer", 10.0, 9.0, 0.0011, -0.0118, 0.0114),
    ("volume", 2.0, 3.3273, 0.0, -0.0306, 0.0381), ("volume", 3.0, 4.3331, 0.0, -0.0273, 0.0340),
    ("volume", 5.0, 5.9219, 0.0, -0.0205, 0.0217), ("volume", 10.0, 8.8354, 0.0, -0.0125, 0.0096)])
def test_documented_blockiness_and_errors(mode, aspect, n, err_v, err_ax, err_perp):
    sq = superquadric_rod(1e-3, aspect * 1e-3, 1000.0, mode)
    assert sq.errors["volume"] == pytest.approx(err_v, abs=2e-4)
    assert sq.blockiness[0] == pytest.approx(n, abs=1e-4)
    i_ax, i_perp = rod_inertia(1e-3, aspect * 1e-3, 1000.0)
    assert sq.errors["inertia_axial"] == pytest.approx(sq.inertia[2] / i_ax - 1)
    assert sq.errors["inertia_axial"] == pytest.approx(err_ax, abs=2e-4)
    assert sq.errors["inertia_perp"] == pytest.approx(err_perp, abs=2e-4)


def test_bad_input():
    with pytest.raises(ValueError):
        superquadric_rod(1e-3, 0.5e-3, 1000.0)
    with pytest.raises(ValueError):
        blockiness_for_volume(0.9)
    with pytest.raises(ValueError):
        superquadric_rod(1e-3, 2e-3, 1000.0, mode="nearest")


def _eval_deck_variable(expr: str, q) -> float:
    for k in range(4, 0, -1):
        expr = expr.replace(f"c_sq_quat[{k}]", repr(q[k - 1]))
    return eval(expr, {"__builtins__": {}})  # noqa: S307 - our own constant expressions


@pytest.mark.parametrize("q", [(1.0, 0.0, 0.0, 0.0), QUAT_ALONG_X, (0.5, 0.5, 0.5, 0.5),
                               (0.3, -0.4, 0.1, math.sqrt(1 - 0.26))])
def test_deck_variables_give_the_trajectory_convention(q):
    n = math.sqrt(sum(c * c for c in q))
    q = tuple(c / n for c in q)
    axis = quat_rotate(q, (0.0, 0.0, 1.0))                 # LIGGGHTS rod axis is local z
    qs = silowf_quaternion(q)
    assert quat_rotate(qs, (1.0, 0.0, 0.0)) == pytest.approx(axis, abs=1e-12)  # silowf: e_x → axis
    got_q = tuple(_eval_deck_variable(DUMP_VARIABLES[f"sq_q{c}"], q) for c in "wxyz")
    got_a = tuple(_eval_deck_variable(DUMP_VARIABLES[f"sq_a{c}"], q) for c in "xyz")
    assert got_q == pytest.approx(qs, abs=1e-12)
    assert got_a == pytest.approx(axis, abs=1e-12)


def test_x_to_z_and_along_x():
    assert quat_rotate(X_TO_Z, (1.0, 0.0, 0.0)) == pytest.approx((0.0, 0.0, 1.0), abs=1e-15)
    assert quat_rotate(QUAT_ALONG_X, (0.0, 0.0, 1.0)) == pytest.approx((1.0, 0.0, 0.0), abs=1e-15)
    assert quat_mul((1, 0, 0, 0), X_TO_Z) == pytest.approx(X_TO_Z)
