"""The accuracy study's definition: the base scene, the truth, the axes and their points, the metrics."""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any, Sequence

#: the base scene of the study (L/d = 3): narrow scaled silo, D_silo/D = 1.83 (increasing flow rate)
BASE_SCENE: dict[str, Any] = {
    "name": "acc", "engine": "liggghts", "seed": 7001,
    "silo": {"diameter": "11 d*", "orifice_diameter": "6 d*"},
    "grains": {"shape": "rod", "diameter": "2.4 mm", "aspect_ratio": 3, "density": 1120,
               "representation": "multisphere", "spheres_per_rod": 5, "count": 250},
    "contact": {"stiffness_factor": 2.0e4, "restitution": 0.9, "friction": 0.3},
    "time": {"dt_fraction": 0.05, "max_settle_time": 1.5, "max_discharge_time": 4.0, "clog_time": 0.4,
             "timeseries_interval": 0.002, "dump_interval": 0.02},
    "measure": ["discharge", "basal_force", "grains"],
}
EXACT = {"engine": "reference", "grains.representation": "exact"}
#: the most accurate setting: exact spherocylinders, paper stiffness, dt = t_c/100
TRUTH = {**EXACT, "contact.stiffness_factor": 2.0e5, "time.dt_fraction": 0.01}
FORCE_MEASURE = ["discharge", "basal_force", "grains", "contacts", "wall_contacts"]
#: a settle-only run (the discharge is cut short) for the same-configuration contact-force error
FORCE_RUN = {"measure": FORCE_MEASURE, "time.max_discharge_time": 0.02, "time.dump_interval": 0.5}

METRICS = {  # key → (column in the per-run table, label, kind) ; kind 'rel' = relative to truth, 'abs' = itself
    "initial_flow": ("initial_flow_rate_grains_per_s", "initial flow rate", "rel"),
    "peak_flow": ("peak_flow_rate_grains_per_s", "peak flow rate", "rel"),
    "phi_settled": ("packing_fraction_settled", "settled packing fraction", "rel"),
    "orifice_phi": ("orifice_phi", "orifice-region ⟨φ⟩", "rel"),
    "orifice_vz": ("orifice_vz_m_per_s", "orifice-region ⟨v_z⟩", "rel"),
    "force": ("force_error_median", "contact force error (median |ΔF|/m_p g)", "abs"),
    "energy_drift": ("energy_drift", "energy drift |ΔE|/E0, closed elastic box", "abs"),
}
AXES = ("resolution", "dt", "stiffness", "cg", "output", "ranks", "aspect")


@dataclass
class StudyConfig:
    name: str
    base: dict[str, Any]
    truth: dict[str, Any]
    repeats: int
    axes: dict[str, list[tuple[Any, dict[str, Any]]]]     # axis → [(value, overrides)]
    force_points: list[tuple[Any, dict[str, Any]]]        # resolution values that get a force run
    cg: list[tuple[float, str]]                           # (w / L, kernel)
    cg_default: tuple[float, str] = (0.25, "gaussian")
    aspect_base: dict[str, Any] = field(default_factory=dict)
    aspect_points: list[tuple[Any, dict[str, Any]]] = field(default_factory=list)
    drift_time_s: float = 0.1
    drift_rods: int = 30
    drift_seeds: int = 3
    wall_time_limit_s: float = 1800.0


def _resolution_points(ns: Sequence[int]) -> list[tuple[Any, dict[str, Any]]]:
    pts: list[tuple[Any, dict[str, Any]]] = [(n, {"grains.spheres_per_rod": n}) for n in ns]
    try:
        from ..engines.liggghts.runtime import info
        if info().has_superquadric:
            pts.append(("superquadric", {"grains.representation": "superquadric"}))
    except Exception:  # noqa: BLE001 - no LIGGGHTS: no superquadric point
        pass
    pts.append(("exact", dict(EXACT)))
    return pts


def default_config() -> StudyConfig:
    """The default study (≈ 1.5 CPU-h; see :func:`estimate_study`)."""
    return StudyConfig(
        name="default", base=copy.deepcopy(BASE_SCENE), truth=dict(TRUTH), repeats=3,
        axes={
            "resolution": _resolution_points([2, 3, 5, 9, 17]),
            "dt": [(f, {"time.dt_fraction": f}) for f in (0.06, 0.05, 0.02, 0.01)],
            "stiffness": [(k, {"contact.stiffness_factor": k}) for k in (1e3, 5e3, 2e4, 2e5)],
            "output": [("discharge", {"measure": ["discharge"]}),
                       ("discharge+basal", {"measure": ["discharge", "basal_force"]}),
                       ("grains/0.1s", {"time.dump_interval": 0.1}),
                       ("grains/0.02s", {}),
                       ("grains/0.005s", {"time.dump_interval": 0.005}),
                       ("grains+contacts/0.02s", {"measure": FORCE_MEASURE})],
            "ranks": [("liggghts-2", {}), ("exact-2", dict(EXACT))],
        },
        force_points=[(n, {"grains.spheres_per_rod": n}) for n in (2, 3, 5, 9, 17)],
        cg=[(w, k) for k in ("gaussian", "lucy") for w in (0.125, 0.25, 0.5)],
        aspect_base={"grains.aspect_ratio": 6.1, "grains.count": 150},
        aspect_points=[(n, {"grains.spheres_per_rod": n}) for n in (3, 7, 13)] + [("exact", dict(EXACT))],
    )


def quick_config() -> StudyConfig:
    """A few minutes: tiny fill, soft contacts; the truth is the most accurate *affordable* one here."""
    base = copy.deepcopy(BASE_SCENE)
    base["grains"]["count"] = 100
    base["grains"]["spheres_per_rod"] = 3
    base["silo"] = {"diameter": "10 d*", "orifice_diameter": "6 d*"}
    base["contact"]["stiffness_factor"] = 2.0e3
    base["time"].update(max_settle_time=1.0, max_discharge_time=2.0, dump_interval=0.04)
    return StudyConfig(
        name="quick", base=base, truth={**EXACT, "contact.stiffness_factor": 1.0e4, "time.dt_fraction": 0.02},
        repeats=2,
        axes={"resolution": [(2, {"grains.spheres_per_rod": 2}), (3, {}), ("exact", dict(EXACT))],
              "dt": [(0.05, {}), (0.02, {"time.dt_fraction": 0.02})],
              "output": [("discharge", {"measure": ["discharge"]}), ("grains/0.04s", {})]},
        force_points=[(3, {})],
        cg=[(0.25, "gaussian"), (0.5, "gaussian"), (0.25, "lucy")],
        drift_time_s=0.03, drift_rods=20, drift_seeds=2, wall_time_limit_s=600.0,
    )
