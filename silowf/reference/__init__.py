"""Reference spherocylinder DEM step: true spherocylinders with the paper's contact model.

Native core: silowf.reference._refstep (C++17 + OpenMP).  See docs/reference.md.

OpenMP threads wait passively (they sleep at the end of a parallel loop) unless OMP_WAIT_POLICY is set: the
default of libgomp spins for up to ~20 ms (300 000 PAUSE instructions) at every barrier, which on a shared,
oversubscribed host costs 30x the CPU and 100x the wall time of a 2-thread step (issue #23).  The setting
takes effect only if no module has loaded the OpenMP runtime before this package is imported.
"""

import os

os.environ.setdefault("OMP_WAIT_POLICY", "passive")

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
