"""Parameters of the reference spherocylinder engine (SI units).

`RefParams` holds plain numbers (what the engine needs) and the contact-model revision; `params_from_paper`
maps the paper's dimensionless choices (section 3: kn = k m_p g / d, kt = 2/7 kn, gamma_t = gamma_n, e_n,
mu) onto them.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from ._refstep import ContactModel

__all__ = [
    "ContactModel",
    "MODEL_REVISION",
    "RefParams",
    "SiloGeometry",
    "params_from_paper",
    "spherocylinder_mass_inertia",
    "damping_ratio",
    "contact_time",
    "stability_limit",
    "stability_report",
]

# ContactModel (native enum, an IntEnum): the revision of the contact model, recorded in every run's summary
# (engine_version). The revisions differ only in the Coulomb cap of the tangential force:
#   3 = TOTAL_CAP (2026-12-19): the paper's law, |Ft| = min(|-kt dt - m_eff gamma_t v_t|, mu |Fn|);
#   2 = SPRING_CAP (2026-12-13): LIGGGHTS tangential history, the cap bounds the spring kt |dt| only and the
#       damping is added while sticking; two-sided orifice rim contact and the spring carried over the
#       orifice edge (both kept in 3);  1 = before (not selectable).
#: the latest revision: the default of new runs
MODEL_REVISION = ContactModel.TOTAL_CAP


@dataclass
class RefParams:
    """Contact model, grain shape and time step (all SI).

    d, L: diameter and tip-to-tip length (L = d: sphere); density in kg/m^3.
    kn, kt: spring constants (N/m).  gamman_*, gammat_*: damping rates (1/s); the damping force is
    m_eff * gamma * v (LIGGGHTS `hooke/stiffness`, absolute_damping off), with m_eff = m_i m_j/(m_i+m_j)
    for grain-grain ("gg") and m_eff = m_i for grain-wall ("gw") contacts.  mu_*: Coulomb friction.
    skin: neighbour-list skin (default 0.2 d).  parallel_tol: flat-region tolerance of the contact-
    point choice, relative to r_i + r_j (see docs/reference.md).  contact_model: the revision of the
    contact model (ContactModel, or its number 2 / 3), default MODEL_REVISION.
    """

    d: float
    L: float
    density: float
    kn: float
    kt: float
    gamman_gg: float
    gamman_gw: float
    gammat_gg: float
    gammat_gw: float
    mu_gg: float
    mu_gw: float
    dt: float
    g: float = 9.8
    skin: float | None = None
    parallel_tol: float = 1e-9
    contact_model: ContactModel = MODEL_REVISION
    # informational (filled by params_from_paper)
    e_n: float | None = None
    t_c: float | None = None
    t_c_wall: float | None = None
    extra: dict = field(default_factory=dict)

    @property
    def mass(self) -> float:
        return spherocylinder_mass_inertia(self.d, self.L, self.density)[0]

    def replace(self, **kw) -> "RefParams":
        return replace(self, **kw)

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass
class SiloGeometry:
    """Cylinder of inner radius R_silo (axis z through x = y = 0), base plate z = 0 with a central
    orifice of radius R_orifice closed by a plug while `plug` is True.  Grains whose centre falls below
    z_remove (default -2 L) are removed and counted as discharged.  `cylinder`/`base` switch walls off
    (free-space tests)."""

    R_silo: float = math.inf
    R_orifice: float = 0.0
    plug: bool = True
    z_remove: float | None = None
    cylinder: bool = True
    base: bool = True
    removal: bool = True

    @classmethod
    def free_space(cls) -> "SiloGeometry":
        return cls(cylinder=False, base=False, removal=False)


def spherocylinder_mass_inertia(d: float, L: float, density: float) -> tuple[float, float, float]:
    """(mass, I_parallel, I_perp) of a spherocylinder (cylinder of length L - d + two hemispherical
    caps, parallel-axis terms included); L = d gives a sphere, I = 2/5 m r^2."""
    r = 0.5 * d
    h = max(0.0, L - d)
    mc = density * math.pi * r * r * h
    mh = density * 2.0 / 3.0 * math.pi * r**3
    m = mc + 2 * mh
    ipar = 0.5 * mc * r * r + 0.8 * mh * r * r
    if h == 0.0:
        iperp = ipar
    else:
        iperp = mc * (r * r / 4 + h * h / 12) + 2 * mh * (0.4 * r * r + 0.25 * h * h + 0.375 * h * r)
    return m, ipar, iperp


def damping_ratio(e_n: float) -> float:
    """zeta = -ln e / sqrt(pi^2 + ln^2 e) (e_n = 1 -> 0)."""
    le = math.log(e_n)
    return -le / math.sqrt(math.pi**2 + le * le)


def contact_time(kn: float, m_eff: float, e_n: float) -> float:
    """Duration of a linear spring-dashpot contact (overlap back to 0): pi sqrt(m_eff/kn) sqrt(1 + ln^2 e/pi^2)."""
    le = math.log(e_n)
    return math.pi * math.sqrt(m_eff / kn) * math.sqrt(1.0 + le * le / math.pi**2)


def params_from_paper(
    d: float,
    L: float,
    density: float,
    k: float = 2e5,
    e_n: float = 0.9,
    mu: float = 0.3,
    mu_wall: float = 0.3,
    g: float = 9.8,
    dt_fraction: float = 1.0 / 100.0,
    skin: float | None = None,
) -> RefParams:
    """The paper's model: kn = k m_p g / d, kt = 2/7 kn, gamma_t = gamma_n, e_n for both grain-grain
    (m_eff = m/2) and grain-wall (m_eff = m) centre-directed impacts; dt = dt_fraction * t_c (grain-
    grain t_c).  t_c = pi sqrt(m_eff/kn) sqrt(1 + ln^2 e / pi^2)."""
    m = spherocylinder_mass_inertia(d, L, density)[0]
    kn = k * m * g / d
    zeta = damping_ratio(e_n)
    gn_gg = 2.0 * zeta * math.sqrt(kn / (0.5 * m))
    gn_gw = 2.0 * zeta * math.sqrt(kn / m)
    t_c = contact_time(kn, 0.5 * m, e_n)
    t_cw = contact_time(kn, m, e_n)
    return RefParams(
        d=d,
        L=L,
        density=density,
        kn=kn,
        kt=2.0 / 7.0 * kn,
        gamman_gg=gn_gg,
        gamman_gw=gn_gw,
        gammat_gg=gn_gg,
        gammat_gw=gn_gw,
        mu_gg=mu,
        mu_gw=mu_wall,
        dt=dt_fraction * t_c,
        g=g,
        skin=skin,
        e_n=e_n,
        t_c=t_c,
        t_c_wall=t_cw,
        extra={"k": k, "dt_fraction": dt_fraction, "mass": m},
    )


def _compliances(d: float, L: float, density: float) -> tuple[float, float]:
    """Largest inverse effective masses of one body for a normal and a tangential contact force
    anywhere on its surface: lambda = 1/m + c^T I^-1 c, c = r_c x e."""
    m, ipar, iperp = spherocylinder_mass_inertia(d, L, density)
    r = 0.5 * d
    hl = 0.5 * max(0.0, L - d)  # half segment length
    lam_n = 1.0 / m + hl * hl / iperp
    # tangential: c = s (a x t) + r (n x t); with x = (n x t).a : |c_perp| <= |s| + r sqrt(1-x^2), c.a = r x
    x = np.linspace(0.0, 1.0, 2001)
    lam_t = float(np.max(1.0 / m + (hl + r * np.sqrt(1 - x * x)) ** 2 / iperp + (r * x) ** 2 / ipar))
    return lam_n, lam_t


def stability_report(p: RefParams) -> dict:
    """Stability of the explicit integrator: a linear spring k on inverse effective mass lambda has
    omega^2 = k lambda; velocity Verlet is stable for dt < 2/omega_max.  The worst case is a grain-
    grain contact hit at both tips (normal: lambda = 2 (1/m + (L/2 - r)^2 / I_perp)), or the
    tangential spring at a tip with its r x t arm spinning the rod about its own axis."""
    lam_n, lam_t = _compliances(p.d, p.L, p.density)
    w2_n = p.kn * 2.0 * lam_n
    w2_t = p.kt * 2.0 * lam_t
    w_max = math.sqrt(max(w2_n, w2_t))
    m = spherocylinder_mass_inertia(p.d, p.L, p.density)[0]
    return {
        "dt_max": 2.0 / w_max,
        "omega_max": w_max,
        "which": "normal" if w2_n >= w2_t else "tangential",
        "m_eff_min_normal": 1.0 / (2.0 * lam_n),
        "m_eff_min_tangential": 1.0 / (2.0 * lam_t),
        "m_eff_centre": 0.5 * m,
        "dt": p.dt,
        "dt_over_limit": p.dt * w_max / 2.0,
    }


def stability_limit(p: RefParams) -> float:
    """Largest stable dt (s) = 2 / omega_max (see stability_report)."""
    return stability_report(p)["dt_max"]
