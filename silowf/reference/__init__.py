"""Reference spherocylinder DEM step: true spherocylinders with the paper's contact model.

Native core: silowf.reference._refstep (C++17 + OpenMP).  See docs/reference.md.
"""

from .engine import WALL_NAMES, ReferenceEngine, evaluate_forces, set_threads
from .fill import layered_fill, random_fill
from .params import (
    MODEL_REVISION,
    ContactModel,
    RefParams,
    SiloGeometry,
    contact_time,
    damping_ratio,
    params_from_paper,
    spherocylinder_mass_inertia,
    stability_limit,
    stability_report,
)

__all__ = [
    "ReferenceEngine",
    "evaluate_forces",
    "set_threads",
    "WALL_NAMES",
    "MODEL_REVISION",
    "ContactModel",
    "RefParams",
    "SiloGeometry",
    "params_from_paper",
    "stability_limit",
    "stability_report",
    "spherocylinder_mass_inertia",
    "damping_ratio",
    "contact_time",
    "random_fill",
    "layered_fill",
]
