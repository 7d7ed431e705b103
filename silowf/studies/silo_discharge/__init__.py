"""The silo-discharge study (Pongó et al., New J. Phys. 24 (2022) 103036, scaled): the report products beside
the generic ones, each figure in the formats asked for with the CSV of what it plots, each defined in its
module:

- :mod:`.beverloo`: ``beverloo`` (+ ``beverloo_fit.csv``), the Beverloo fit of the initial flow rate;
- :mod:`.basal`: ``basal_force`` (F_b / W_Dsilo, early F_b / (m g)) and ``packing_vs_aspect``;
- :mod:`.bands`: ``flow_trend``, ``regime_trend`` and ``flow_bands.csv``, the secondary flow-rate ratios in
  fixed bands of m/m_Dsilo (the primary trend test, ``trend.csv``, is the generic :mod:`silowf.campaign.trend`);
- :mod:`.stagnant`: ``stagnant_zone``, the stagnant share of the bed, raw and normalised by the geometry;
- :mod:`.orifice`: ``orifice_curves``, the orifice region's ⟨φ⟩, ⟨v_z⟩, ⟨O_zz⟩ (the paper's figure 6).
"""

from __future__ import annotations

from pathlib import Path

from .. import ReportInput, Study
from .bands import flow_trend
from .basal import basal_force, packing_vs_aspect
from .beverloo import beverloo
from .orifice import orifice_curves
from .stagnant import stagnant_zone

PRODUCTS = (beverloo, basal_force, packing_vs_aspect, flow_trend, stagnant_zone, orifice_curves)


def products(inp: ReportInput) -> list[Path]:
    """Every product above, in that order."""
    return [path for make in PRODUCTS for path in make(inp)]


STUDY = Study(name="silo-discharge",
              summary="flow rate, basal force, packing, stagnant zone and orifice region of a silo discharge "
                      "(the paper's figures 4–8)",
              products=products)
