"""Run-directory test helpers (tests/test_rundir_*.py): the smallest scene that runs every measurement."""

from __future__ import annotations

#: 20 spheres in an 8 d* silo, settled and discharged in 0.3 s each, every measurement dumped (a few seconds on
#: LIGGGHTS)
TINY = {"name": "tiny", "seed": 7, "silo": {"diameter": "8 d*", "orifice_diameter": "5 d*"},
        "grains": {"shape": "sphere", "diameter": "2.4 mm", "count": 20},
        "contact": {"stiffness_factor": 2.0e4},
        "time": {"dt_fraction": 0.05, "max_settle_time": 0.3, "max_discharge_time": 0.3, "clog_time": 0.2,
                 "dump_interval": 0.05},
        "measure": ["discharge", "basal_force", "grains", "contacts", "wall_contacts"]}
