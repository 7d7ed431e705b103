"""Constants and helpers of the export tests (imported by name: a conftest is not a module to import)."""

from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parent.parent / "data" / "liggghts"
#: 20 exact spherocylinders (L/d = 2) in a silo 8 d* wide with a 5 d* orifice: about 7 s on the reference engine.
TINY_RODS = {"name": "export-rods", "engine": "reference", "seed": 7,
             "silo": {"diameter": "8 d*", "orifice_diameter": "5 d*"},
             "grains": {"shape": "rod", "aspect_ratio": 2, "representation": "exact", "diameter": "2.4 mm",
                        "count": 20},
             "contact": {"stiffness_factor": 2.0e4},
             "time": {"dt_fraction": 0.05, "max_settle_time": 0.3, "max_discharge_time": 0.3, "clog_time": 0.2,
                      "dump_interval": 0.05},
             "measure": ["discharge", "basal_force", "grains", "contacts", "wall_contacts"]}
#: The fields files the run fixture computes: (r, z) with two snapshots, Cartesian with one.
RZ_FIELDS = "rz.h5"
XYZ_FIELDS = "xyz.h5"


def quaternion_rotates_ex(q: np.ndarray) -> np.ndarray:
    """R(q) e_x for unit quaternions (w, x, y, z), one per row."""
    w, x, y, z = q.T
    return np.column_stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)])
