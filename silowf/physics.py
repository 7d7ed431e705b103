"""Grain physics shared by the scene model and the engines: spherocylinder volume and inertia, the linear
spring–dashpot's damping ratio and contact time, the poured-fill packing estimate. SI units throughout."""

from __future__ import annotations

import math


def spherocylinder_volume(d: float, L: float) -> float:
    """Volume (m³) of a spherocylinder of diameter d and tip-to-tip length L ≥ d."""
    return math.pi * d * d * (L - d) / 4.0 + math.pi * d ** 3 / 6.0


def estimated_packing_fraction(aspect_ratio: float) -> float:
    """Poured-fill packing fraction used only to size a fill before it is measured.

    Frictional poured fills: ≈0.60 for spheres, falling with elongation for L/d ≥ 2 (physics notes:
    Freeman et al., Granular Matter 21 (2019) 84); linear between 0.60 (L/d = 1) and 0.50 (L/d = 6).
    """
    return max(0.45, 0.60 - 0.02 * (aspect_ratio - 1.0))


def damping_ratio(e_n: float) -> float:
    """ζ of a linear spring–dashpot giving restitution e_n: ζ = −ln e / √(π² + ln² e)."""
    if e_n >= 1.0:
        return 0.0
    le = math.log(e_n)
    return -le / math.sqrt(math.pi ** 2 + le * le)


def contact_time(kn: float, m_eff: float, e_n: float) -> float:
    """Binary contact time (s) of the damped linear spring: π / √(kn/m_eff (1 − ζ²))."""
    z = damping_ratio(e_n)
    return math.pi / math.sqrt(kn / m_eff * (1.0 - z * z))


def rod_inertia(d: float, L: float, density: float) -> tuple[float, float]:
    """Principal moments (I_axial, I_perp) in kg m² of a solid spherocylinder, axis along the rod."""
    r = d / 2.0
    h = L - d  # cylinder length
    m_cyl = density * math.pi * r * r * h
    m_hemi = density * 2.0 / 3.0 * math.pi * r ** 3
    i_axial = m_cyl * r * r / 2.0 + 2.0 * (2.0 / 5.0) * m_hemi * r * r
    i_cyl_perp = m_cyl * (3.0 * r * r + h * h) / 12.0
    # hemisphere: about its own centre of mass (3/8 r from the flat face): 83/320 m r²
    c = h / 2.0 + 3.0 * r / 8.0
    i_hemi_perp = m_hemi * (83.0 / 320.0) * r * r + m_hemi * c * c
    return i_axial, i_cyl_perp + 2.0 * i_hemi_perp
