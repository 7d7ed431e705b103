"""The derived scene: every value silowf computes from a validated scene, SI, frozen and typed.

:class:`ResolvedScene` is what :func:`silowf.scene.resolve` returns (computed once per scene and kept on
it); :class:`ResolvedRecord` is the content of a run's ``scene.resolved.json`` (the derived scene as the
engine runs it, with the canonical scene, its hash and the engine's extras), written by the engines and
read back, checked, by :func:`load_resolved`. The JSON keys are a public contract: ``to_json_dict()``
gives the same keys, in the same order, with the same values as before these types existed.

The key ``grains.spheres_per_rod`` has two meanings in two places, kept apart here by two names: in the
derived scene (and so in ``scene_hash``) it is the multisphere representation's sphere count
(:attr:`ResolvedGrains.spheres_per_rod`); in ``scene.resolved.json`` it is the number of atoms one grain
has in the engine's dumps (:attr:`ResolvedRecord.atoms_per_grain`: 1 for spheres, superquadrics and exact
spherocylinders).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, get_type_hints

from .errors import InputError
from .jsonfile import number, read_object, read_object_if_present, section, text


@dataclass(frozen=True)
class ResolvedSilo:
    """The silo in metres: a cylinder on a flat base with a central orifice."""

    diameter_m: float           # inner diameter D_silo
    height_m: float             # wall height (at least what the loose insertion cloud needs)
    orifice_diameter_m: float   # D
    base_z_m: float             # z of the base plate
    D_over_d_star: float        # D / d* (dimensionless)
    Dsilo_over_D: float         # D_silo / D (dimensionless)


@dataclass(frozen=True)
class ResolvedGrains:
    """One grain and the fill. ``length_m`` is tip to tip (= ``diameter_m`` for a sphere)."""

    shape: str                  # "sphere" or "rod"
    diameter_m: float           # d (rod diameter; a sphere's diameter)
    length_m: float             # L, tip to tip
    aspect_ratio: float         # L / d
    d_star_m: float             # d*, the diameter of the sphere of the same volume
    volume_m3: float            # V_p
    mass_kg: float              # m_p
    density_kg_m3: float        # ρ_p
    representation: str         # "sphere", "multisphere", "superquadric" or "exact"
    spheres_per_rod: int        # the multisphere representation's spheres along a rod (the scene's; 1: sphere)
    count: int                  # grains inserted
    fill_height_estimate_m: float   # settled fill height from the estimated packing fraction
    packing_fraction_estimate: float  # dimensionless
    insert_height_m: float      # height of the loose cloud the grains are inserted as


@dataclass(frozen=True)
class ResolvedContact:
    """The linear spring–dashpot contact law with Coulomb friction."""

    kn_N_per_m: float           # normal stiffness
    kt_N_per_m: float           # tangential stiffness
    restitution: float          # normal coefficient of restitution e_n
    damping_ratio: float        # ζ of the normal dashpot (dimensionless)
    gamman_grain_grain_per_s: float  # LIGGGHTS' gamman for grain–grain contacts, 1/s
    gamman_grain_wall_per_s: float   # the same for grain–wall contacts, 1/s
    friction: float             # grain–grain μ
    wall_friction: float        # grain–wall μ
    stiffness_factor: float     # k in kn = k m_p g / d


@dataclass(frozen=True)
class ResolvedTime:
    """Integration: contact times and the time step, s."""

    contact_time_s: float       # binary grain–grain contact time t_c
    contact_time_min_s: float   # t_c of a rod's tip contact (≤ t_c)
    dt_s: float                 # time step
    steps_per_contact: float    # t_c / dt


@dataclass(frozen=True)
class ResolvedScene:
    """Every derived value of a scene (SI); :func:`silowf.scene.resolve` makes it."""

    silo: ResolvedSilo
    grains: ResolvedGrains
    contact: ResolvedContact
    time: ResolvedTime
    m_Dsilo_estimate_kg: float  # mass of grains in a silo-diameter-tall column (Janssen's scale)
    W_Dsilo_estimate_N: float   # its weight
    gravity_m_per_s2: float     # g

    def to_json_dict(self) -> dict[str, Any]:
        """The derived scene as the JSON object silowf writes and hashes (its keys and order are a contract)."""
        return {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(ResolvedScene)}


def _plain(value: Any) -> Any:
    return dataclasses.asdict(value) if dataclasses.is_dataclass(value) and not isinstance(value, type) else value


@dataclass(frozen=True)
class ResolvedRecord(ResolvedScene):
    """``scene.resolved.json``: the derived scene as the engine runs it (e.g. the reference engine's rods are
    ``representation: exact``), the canonical scene (JSON data), its ``scene_hash``, the dump's atoms per grain
    and ``deck``, the engine's own numbers (``dt_s``, ``counter_z_m`` in m, and per engine: step counts,
    seeds, ranks or threads, the contact-model revision, …)."""

    scene: dict[str, Any]
    scene_hash: str
    atoms_per_grain: int        # atoms of one grain in the engine's dumps (the file's grains.spheres_per_rod)
    deck: dict[str, Any]

    @classmethod
    def of(cls, resolved: ResolvedScene, *, scene: dict[str, Any], scene_hash: str, atoms_per_grain: int,
           deck: dict[str, Any]) -> "ResolvedRecord":
        parts = {f.name: getattr(resolved, f.name) for f in dataclasses.fields(ResolvedScene)}
        return cls(**parts, scene=scene, scene_hash=scene_hash, atoms_per_grain=atoms_per_grain, deck=deck)

    def to_json_dict(self) -> dict[str, Any]:
        """The content of ``scene.resolved.json`` (the same keys, order and values as ever)."""
        derived = super().to_json_dict()
        derived["grains"]["spheres_per_rod"] = self.atoms_per_grain
        return {"scene": self.scene, "scene_hash": self.scene_hash, **derived, "deck": self.deck}


# ---------------------------------------------------------------------------------------------------
# Reading scene.resolved.json back

_SECTIONS = {"silo": ResolvedSilo, "grains": ResolvedGrains, "contact": ResolvedContact, "time": ResolvedTime}
_TOP = ("m_Dsilo_estimate_kg", "W_Dsilo_estimate_N", "gravity_m_per_s2")
_MISSING = object()
_WHAT = {float: "a number", int: "an integer", str: "a string", dict: "an object"}
RESOLVED_WHAT = "a resolved scene"  # what the file holds, in messages


def _checked(path: Path, data: dict[str, Any], key: str, where: str, kind: type) -> Any:
    """``data[key]`` if it is a ``kind`` (float: any JSON number; never a boolean), else InputError naming the
    file and the field ``where.key``."""
    v = data.get(key, _MISSING)
    ok = (isinstance(v, (int, float)) if kind is float else isinstance(v, kind)) and not isinstance(v, bool)
    if ok:
        return v
    name = f"{where}.{key}" if where else key
    shown = "missing" if v is _MISSING else f"got {json.dumps(v)[:40]}"
    raise InputError(f"{path}: field {name!r} must be {_WHAT[kind]} ({shown}; not a scene.resolved.json silowf "
                     "writes)")


def _from_json(data: dict[str, Any], path: Path) -> ResolvedRecord:
    """The record in ``data`` (read from ``path``), checked field by field."""
    scene = _checked(path, data, "scene", "", dict)
    parts: dict[str, Any] = {}
    for part, cls in _SECTIONS.items():
        sec = _checked(path, data, part, "", dict)
        values = {name: _checked(path, sec, name, part, kind) for name, kind in get_type_hints(cls).items()}
        parts[part] = values
    grains = parts["grains"]
    # the file's spheres_per_rod is the dumps' atoms per grain; the representation's sphere count is the scene's
    atoms_per_grain = grains["spheres_per_rod"]
    if grains["shape"] == "rod":
        grains["spheres_per_rod"] = _checked(path, _checked(path, scene, "grains", "scene", dict), "spheres_per_rod",
                                             "scene.grains", int)
    else:
        grains["spheres_per_rod"] = 1
    return ResolvedRecord(**{k: _SECTIONS[k](**v) for k, v in parts.items()},
                          **{k: _checked(path, data, k, "", float) for k in _TOP},
                          scene=scene, scene_hash=_checked(path, data, "scene_hash", "", str),
                          atoms_per_grain=atoms_per_grain, deck=_checked(path, data, "deck", "", dict))


def load_resolved(path: str | Path) -> ResolvedRecord:
    """A run's ``scene.resolved.json`` (:data:`silowf.rundir.RESOLVED_NAME`), typed; InputError (exit 2) naming
    the file (and the field) if it is absent, not JSON or not one an engine of silowf wrote."""
    path = Path(path)
    return _from_json(read_object(path, RESOLVED_WHAT, "the resolved scene written by 'silowf run'"), path)


@dataclass(frozen=True)
class RunMeta:
    """What a report shows of a run from its ``scene.resolved.json``, which may be partial: an imported run's
    (``silowf import``: ``source: import``, the silo and the grains' size from the dumps, values it could not
    tell null), or none at all (every field None). Lengths in m; ratios dimensionless."""

    shape: str | None           # "sphere" or "rod"
    d_star_m: float | None      # d*, the diameter of the sphere of the same volume
    D_over_d_star: float | None  # orifice diameter / d*
    aspect_ratio: float | None  # L / d (1 for a sphere whose record does not say)


def load_run_meta(path: str | Path) -> RunMeta:
    """The :class:`RunMeta` of a ``scene.resolved.json`` (a partial record, or no file, read as far as it goes);
    InputError (exit 2) naming the file and the field if it is not a JSON object or a value there has the wrong
    type."""
    path = Path(path)
    data = read_object_if_present(path, RESOLVED_WHAT) or {}
    grains, silo = section(data, "grains", path), section(data, "silo", path)
    shape = text(grains, "shape", path, "grains")
    aspect = number(grains, "aspect_ratio", path, "grains")
    return RunMeta(shape=shape, d_star_m=number(grains, "d_star_m", path, "grains"),
                   D_over_d_star=number(silo, "D_over_d_star", path, "silo"),
                   aspect_ratio=1.0 if aspect is None and shape == "sphere" else aspect)
