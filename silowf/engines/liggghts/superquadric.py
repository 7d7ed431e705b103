"""Spherocylinder rods as LIGGGHTS superquadrics: the shape mapping, its errors, and the deck keys.

LIGGGHTS' superquadric (Podlozhnyuk et al., Comp. Part. Mech. 4 (2017) 101) with half-axes (a1, a2, a3)
and blockiness (n1, n2) is the body

    (|x/a1|^n2 + |y/a2|^n2)^(n1/n2) + |z/a3|^n1 <= 1 ,

so its local **z** axis is the one with its own blockiness n1; with n2 = 2 the cross-sections normal to
z are circles (LIGGGHTS' ``isCylinder`` case, whose main axis is z). A spherocylinder of tip-to-tip
length L and diameter d (axis along z) is mapped to

    a1 = a2 = d/2,  a3 = L/2,  n2 = 2,  n1 = n_V rounded to an integer (mode "integer", the default),
    where V_superquadric(n_V) = V_spherocylinder(d, L),

and LIGGGHTS is given the density ρ' = ρ V_spherocylinder / V_superquadric(n1), so the **mass is exact**
along with the length and the diameter; the volume is off by the rounding (L/d = 2: n1 = 3, −3.3 %;
L/d = 3: n1 = 4, −1.7 %; |ΔV| ≤ 0.5 % for L/d ≥ 4). Integer blockiness matters for cost: LIGGGHTS then
evaluates the shape function with integer powers instead of ``pow`` (which took 70 % of a settled-bed step
with n1 = 3.33; integer n1 = 3 made that step 3.3× faster). Mode "volume" keeps n1 = n_V (volume exact
too, ρ' = ρ). The profile is r(z) = (d/2) (1 − |z/a3|^n1)^(1/n1): thinner than the rod in its middle,
blunter at the tips. Inertia errors (``superquadric_rod(...).errors`` for any L/d): "integer" at L/d = 2
I_axial −4.7 %, I_perp +0.1 %; L/d = 3 −3.7 %, +1.3 %; L/d = 5 −2.0 %, +2.4 %; "volume" at L/d = 3
−2.7 %, +3.4 %. L = d gives the sphere (n1 = 2) exactly.

Orientation: the LIGGGHTS quaternion q rotates the local z (the rod axis) onto the lab frame. silowf's
trajectory convention (docs/formats.md) is a quaternion that rotates the template axis **e_x** onto the
rod axis; the deck dumps q' = q ⊗ r, where r = (√½, 0, −√½, 0) rotates e_x onto e_z, and the axis
R(q) e_z. Both are computed in the deck from ``compute property/atom quat1..quat4`` (a property this
project's LIGGGHTS build adds, scripts/liggghts-patches/).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ...physics import rod_inertia, spherocylinder_volume

#: Blockiness range LIGGGHTS accepts (>= 2) and a practical upper limit (the contact detection becomes
#: stiff for very blocky particles; n ≈ 13 at L/d = 20, the largest L/d a scene allows).
MIN_BLOCKINESS = 2.0
MAX_BLOCKINESS = 40.0
#: Components of r, the rotation taking e_x onto e_z (−90° about y): q_silowf = q_liggghts ⊗ r.
_C = math.sqrt(0.5)


def beta(x: float, y: float) -> float:
    """Euler's beta function B(x, y) for x, y > 0."""
    return math.exp(math.lgamma(x) + math.lgamma(y) - math.lgamma(x + y))


def superquadric_volume(a1: float, a2: float, a3: float, n1: float, n2: float) -> float:
    """Volume of the superquadric (as LIGGGHTS defines it): 2 a1 a2 a3 ε1 ε2 B(ε1/2+1, ε1) B(ε2/2, ε2/2), ε = 2/n."""
    e1, e2 = 2.0 / n1, 2.0 / n2
    return 2.0 * a1 * a2 * a3 * e1 * e2 * beta(e1 / 2.0 + 1.0, e1) * beta(e2 / 2.0, e2 / 2.0)


def superquadric_inertia(a1: float, a2: float, a3: float, n1: float, n2: float,
                         density: float) -> tuple[float, float, float]:
    """Principal moments (I_xx, I_yy, I_zz) in kg m² about the centre (Jaklič et al., Segmentation and
    Recovery of Superquadrics, 2000, eq. 2.60), ε = 2/n."""
    e1, e2 = 2.0 / n1, 2.0 / n2
    pre = 0.5 * density * a1 * a2 * a3 * e1 * e2
    b_xy = beta(1.5 * e2, 0.5 * e2) * beta(0.5 * e1, 2.0 * e1 + 1.0)
    b_z = 4.0 * beta(0.5 * e2, 0.5 * e2 + 1.0) * beta(1.5 * e1, e1 + 1.0)
    i_xx = pre * (a2 * a2 * b_xy + a3 * a3 * b_z)
    i_yy = pre * (a1 * a1 * b_xy + a3 * a3 * b_z)
    i_zz = pre * (a1 * a1 + a2 * a2) * b_xy
    return i_xx, i_yy, i_zz


def profile_radius(z: float, radius: float, half_length: float, n: float) -> float:
    """Radius of the rod-like superquadric (n2 = 2) at height z along its axis."""
    t = abs(z) / half_length
    return radius * max(0.0, 1.0 - t ** n) ** (1.0 / n) if t < 1.0 else 0.0


def spherocylinder_radius(z: float, d: float, L: float) -> float:
    """Radius of the spherocylinder (diameter d, tip-to-tip length L) at height z along its axis."""
    r, h = d / 2.0, (L - d) / 2.0
    u = abs(z)
    if u <= h:
        return r
    return math.sqrt(max(0.0, r * r - (u - h) ** 2)) if u < h + r else 0.0


def blockiness_for_volume(aspect_ratio: float) -> float:
    """The n1 for which the superquadric (d/2, d/2, L/2; n1, 2) has the spherocylinder's volume.

    Its volume fraction of the circumscribed cylinder, B(1/n, 2/n + 1)/n, rises monotonically from 2/3
    (n = 2) to 1 (n → ∞); the spherocylinder's is 1 − d/(3L). Solved by bisection to 1e-13.
    """
    if not aspect_ratio >= 1.0:
        raise ValueError(f"aspect ratio L/d must be >= 1 (got {aspect_ratio!r})")
    target = 1.0 - 1.0 / (3.0 * aspect_ratio)

    def frac(n: float) -> float:
        return beta(1.0 / n, 2.0 / n + 1.0) / n

    if target <= frac(MIN_BLOCKINESS) + 1e-15:
        return MIN_BLOCKINESS
    lo, hi = MIN_BLOCKINESS, MAX_BLOCKINESS
    if frac(hi) < target:
        raise ValueError(f"L/d = {aspect_ratio:g} needs blockiness > {MAX_BLOCKINESS:g}")
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if frac(mid) < target:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-13:
            break
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class SuperquadricRod:
    """A spherocylinder (d, L, density) and the superquadric that stands in for it."""

    diameter: float
    length: float
    density: float
    mode: str                              # "integer" (default) or "volume"
    engine_density: float                  # the density LIGGGHTS is given (mass exact)
    half_axes: tuple[float, float, float]  # (a1, a2, a3): rod axis = local z
    blockiness: tuple[float, float]        # (n1, n2)
    volume: float                          # superquadric volume, m³
    mass: float                            # engine_density × superquadric volume, kg
    inertia: tuple[float, float, float]    # superquadric (I_xx, I_yy, I_zz), kg m²
    target_volume: float                   # spherocylinder volume, m³
    target_inertia: tuple[float, float]    # spherocylinder (I_axial, I_perp), kg m²
    errors: dict[str, float] = field(default_factory=dict)

    @property
    def aspect_ratio(self) -> float:
        return self.length / self.diameter


MODES = ("integer", "volume")


def superquadric_rod(d: float, L: float, density: float, mode: str = "integer") -> SuperquadricRod:
    """The length-, diameter- and mass-preserving superquadric for a spherocylinder (see module doc);
    ``mode="volume"``: non-integer blockiness that also preserves the volume."""
    if not (d > 0 and L >= d and density > 0):
        raise ValueError(f"need d > 0, L >= d, density > 0 (got d={d!r}, L={L!r}, density={density!r})")
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES} (got {mode!r})")
    n = blockiness_for_volume(L / d)
    if mode == "integer":
        n = float(max(2, round(n)))
    a = (d / 2.0, d / 2.0, L / 2.0)
    V = superquadric_volume(*a, n, 2.0)
    V0 = spherocylinder_volume(d, L)
    rho = density * V0 / V if mode == "integer" else density
    inertia = superquadric_inertia(*a, n, 2.0, rho)
    i_ax, i_perp = rod_inertia(d, L, density)
    # largest radial gap between the two profiles, in units of d (sampled along the axis)
    zs = [L / 2.0 * k / 400 for k in range(401)]
    gap = max(abs(profile_radius(z, d / 2.0, L / 2.0, n) - spherocylinder_radius(z, d, L)) for z in zs) / d
    errors = {"volume": V / V0 - 1.0, "mass": rho * V / (density * V0) - 1.0, "inertia_axial": inertia[2] / i_ax - 1.0,
              "inertia_perp": inertia[0] / i_perp - 1.0, "max_radius_gap_over_d": gap}
    return SuperquadricRod(diameter=d, length=L, density=density, mode=mode, engine_density=rho, half_axes=a,
                           blockiness=(n, 2.0), volume=V, mass=rho * V, inertia=inertia, target_volume=V0,
                           target_inertia=(i_ax, i_perp), errors=errors)


# ---------------------------------------------------------------------------------------------------
# Orientation conventions


def quat_mul(p: tuple[float, ...], q: tuple[float, ...]) -> tuple[float, float, float, float]:
    """Hamilton product p ⊗ q of scalar-first quaternions."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return (pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw)


def quat_rotate(q: tuple[float, ...], v: tuple[float, float, float]) -> tuple[float, float, float]:
    """R(q) v for a unit scalar-first quaternion q."""
    w, x, y, z = q
    vx, vy, vz = v
    return ((1 - 2 * (y * y + z * z)) * vx + 2 * (x * y - w * z) * vy + 2 * (x * z + w * y) * vz,
            2 * (x * y + w * z) * vx + (1 - 2 * (x * x + z * z)) * vy + 2 * (y * z - w * x) * vz,
            2 * (x * z - w * y) * vx + 2 * (y * z + w * x) * vy + (1 - 2 * (x * x + y * y)) * vz)


#: r: rotates e_x onto e_z (the LIGGGHTS rod axis).
X_TO_Z = (_C, 0.0, -_C, 0.0)
#: LIGGGHTS orientation that lays the rod (local z) along lab x / lab z.
QUAT_ALONG_X = (_C, 0.0, _C, 0.0)
QUAT_ALONG_Z = (1.0, 0.0, 0.0, 0.0)


def silowf_quaternion(q_liggghts: tuple[float, ...]) -> tuple[float, float, float, float]:
    """The trajectory-convention quaternion (rotates e_x onto the axis) of a LIGGGHTS superquadric."""
    return quat_mul(q_liggghts, X_TO_Z)


#: Per-atom variables of the deck, from ``compute sq_quat all property/atom quat1 quat2 quat3 quat4``
#: (c_sq_quat[1..4] = w, x, y, z): q' = q ⊗ r (expanded) and the axis R(q) e_z.
DUMP_VARIABLES = {
    "sq_qw": f"{_C!r}*(c_sq_quat[1]+c_sq_quat[3])",
    "sq_qx": f"{_C!r}*(c_sq_quat[2]+c_sq_quat[4])",
    "sq_qy": f"{_C!r}*(c_sq_quat[3]-c_sq_quat[1])",
    "sq_qz": f"{_C!r}*(c_sq_quat[4]-c_sq_quat[2])",
    "sq_ax": "2.0*(c_sq_quat[2]*c_sq_quat[4]+c_sq_quat[1]*c_sq_quat[3])",
    "sq_ay": "2.0*(c_sq_quat[3]*c_sq_quat[4]-c_sq_quat[1]*c_sq_quat[2])",
    "sq_az": "1.0-2.0*(c_sq_quat[2]*c_sq_quat[2]+c_sq_quat[3]*c_sq_quat[3])",
}
#: ``dump custom`` fields of the bodies dump, in the order of render.BODY_COLUMNS
#: (id x y z vx vy vz omegax omegay omegaz qw qx qy qz mass ax ay az).
DUMP_FIELDS = ["id", "x", "y", "z", "vx", "vy", "vz", "omegax", "omegay", "omegaz",
               "v_sq_qw", "v_sq_qx", "v_sq_qy", "v_sq_qz", "mass", "v_sq_ax", "v_sq_ay", "v_sq_az"]


def deck_keys(d: float, L: float, density: float, mode: str = "integer") -> dict[str, Any]:
    """Template keys for a superquadric rod deck (all numbers; see templates/liggghts/*.j2)."""
    sq = superquadric_rod(d, L, density, mode)
    a1, a2, a3 = sq.half_axes
    n1, n2 = sq.blockiness
    return {
        "sq_shape": f"{a1!r} {a2!r} {a3!r}",
        "sq_blockiness": f"{n1!r} {n2!r}",
        "sq_density": sq.engine_density,
        "sq_variables": dict(DUMP_VARIABLES),
        "sq_dump_fields": " ".join(DUMP_FIELDS),
        "sq_summary": {"mode": sq.mode, "density_kg_m3": sq.engine_density,
                       "half_axes_m": list(sq.half_axes), "blockiness": list(sq.blockiness),
                       "volume_m3": sq.volume, "mass_kg": sq.mass, "inertia_kg_m2": list(sq.inertia),
                       "errors": dict(sq.errors)},
    }
