"""Scene model: a YAML file → a validated, typed description of one silo discharge, plus derived values.

All quantities are SI. Lengths in a scene may be written in metres (a number, or ``"144 mm"``) or in
units of the grain: ``"12 d*"`` (equivalent-volume sphere diameter), ``"3 d"`` (rod diameter), ``"2 L"``
(rod length, tip to tip) and, for heights, ``"2.5 D_silo"``. Defaults are the paper's (Pongó et al.,
New J. Phys. 24 (2022) 103036, section 3): ρ_p = 1120 kg/m³, kn = 2e5 m_p g/d, kt = 2/7 kn, γt = γn,
e_n = 0.9, μ = 0.3, g = 9.8 m/s².
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, Mapping

from pydantic import (BaseModel, ConfigDict, Field, GetCoreSchemaHandler, PrivateAttr, StrictInt,
                      ValidationError, field_validator, model_serializer, model_validator)
from pydantic_core import core_schema

from .engine_registry import ENGINES
from .errors import InputError
from .physics import contact_time, damping_ratio, estimated_packing_fraction, rod_inertia, spherocylinder_volume
from .resolved import ResolvedContact, ResolvedGrains, ResolvedScene, ResolvedSilo, ResolvedTime
from .yamlfile import load_yaml_mapping

GRAVITY = 9.8  # m/s², the paper's value
MEASUREMENTS = ("discharge", "basal_force", "grains", "contacts", "wall_contacts")

MAX_GRAINS = 2_000_000       # grains in one scene, however the fill is given
MAX_STEPS = 2 ** 31 - 1      # time steps of any phase or output interval: the engines count them in C ints


def _num(x: float) -> str:
    """A number for a message: integral values below 1e7 in full (10000), others to 6 digits."""
    return str(int(x)) if math.isfinite(x) and x == int(x) and abs(x) < 1e7 else f"{x:.6g}"


@dataclass(frozen=True)
class Range:
    """The allowed values of a number: finite, ``lo < v ≤ hi`` (``lo ≤ v`` when ``lo_open`` is False), in ``unit``.

    As the metadata of ``Annotated[float, Range(...)]`` it validates a model field: booleans (YAML ``yes``,
    ``true``) and non-finite or out-of-range numbers are refused with a message naming the range.
    """

    lo: float
    hi: float
    unit: str = ""
    lo_open: bool = True

    def __str__(self) -> str:
        interval = f"{'(' if self.lo_open else '['}{_num(self.lo)}, {_num(self.hi)}]"
        return f"{interval} {self.unit}" if self.unit else interval

    def contains(self, v: float) -> bool:
        return math.isfinite(v) and (self.lo < v if self.lo_open else self.lo <= v) and v <= self.hi

    def refusal(self, v: Any, why: str = "", shown: str | None = None) -> str:
        """The message for a value outside the range; ``why``: appended reason; ``shown``: the value as written."""
        got = shown or (_num(v) if isinstance(v, (int, float)) else repr(v))
        return f"must be finite and within {self} (got {got}){why}"

    def check(self, v: float) -> float:
        if not self.contains(v):
            raise ValueError(self.refusal(v))
        return v

    def _no_bool(self, v: Any) -> Any:
        if isinstance(v, bool):
            raise ValueError(f"must be a number within {self}, not a boolean (got {v})")
        return v

    def __get_pydantic_core_schema__(self, source: Any, handler: GetCoreSchemaHandler) -> core_schema.CoreSchema:
        return core_schema.no_info_before_validator_function(
            self._no_bool, core_schema.no_info_after_validator_function(self.check, handler(source)))


LENGTH = Range(1e-6, 1e3, "m", lo_open=False)  # every length, given or derived (silo height, fill)
ASPECT_RATIO = Range(1.0, 20.0, lo_open=False)  # L/d, tip to tip
DENSITY = Range(100.0, 2.0e4, "kg/m³", lo_open=False)
FRICTION = Range(0.0, 2.0, lo_open=False)  # Coulomb μ, grain–grain and grain–wall
SIM_TIME = Range(0.0, 1.0e4, "s")  # phase lengths and output intervals (then also ≤ MAX_STEPS steps)
DT_FRACTION = Range(0.0, 0.1)  # dt / t_c (rods: tighter, from the tip-contact time)

_LENGTH_RE = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(m|mm|d\*|d|L|D_silo)?\s*$")
_LENGTH_UNITS = {"m", "mm", "d*", "d", "L", "D_silo"}


class LengthSpec(BaseModel):
    """A length as written: value and unit (m, mm, d*, d, L, D_silo)."""

    model_config = ConfigDict(frozen=True)
    value: float
    unit: str = "m"

    @model_serializer
    def _as_text(self) -> str:
        return f"{self.value!r} {self.unit}"

    def to_metres(self, scale: dict[str, float]) -> float:
        return self.value * scale[self.unit]

    def __str__(self) -> str:
        return f"{self.value:g} {self.unit}"


def _parse_length(v: Any) -> Any:
    if isinstance(v, LengthSpec):
        return v
    if isinstance(v, bool):
        raise ValueError("a length must be a number (metres) or a string like '12 d*'")
    if isinstance(v, (int, float)):
        spec = LengthSpec(value=float(v), unit="m")
    elif isinstance(v, str):
        m = _LENGTH_RE.match(v)
        if not m:
            raise ValueError(
                f"{v!r} is not a length; write a number (metres) or '<number> <unit>' with unit in "
                "m, mm, d*, d, L, D_silo")
        spec = LengthSpec(value=float(m.group(1)), unit=m.group(2) or "m")
    else:
        raise ValueError("a length must be a number (metres) or a string like '12 d*'")
    if not math.isfinite(spec.value):
        raise ValueError(f"a length must be finite and, in metres, within {LENGTH} (got {v!r})")
    return spec


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_default=True)


class SiloSpec(_Strict):
    """Cylindrical silo with a flat base and a central circular orifice."""

    diameter: LengthSpec = Field(default_factory=lambda: LengthSpec(value=0.144), description="inner diameter")
    height: LengthSpec | None = Field(default=None, description="wall height; default: fits the fill")
    orifice_diameter: LengthSpec = Field(default_factory=lambda: LengthSpec(value=0.05))

    _v = field_validator("diameter", "height", "orifice_diameter", mode="before")(classmethod(lambda cls, v: v if v is None else _parse_length(v)))


class GrainSpec(_Strict):
    """Grain shape and material. ``length`` is tip to tip; a sphere has length = diameter."""

    shape: Literal["sphere", "rod"] = "sphere"
    diameter: LengthSpec = Field(default_factory=lambda: LengthSpec(value=2.4e-3))
    length: LengthSpec | None = None
    aspect_ratio: Annotated[float, ASPECT_RATIO] | None = Field(
        default=None, description="L/d, tip to tip; alternative to length")
    density: Annotated[float, DENSITY] = Field(default=1120.0, description="kg/m³")
    representation: Literal["multisphere", "superquadric", "exact"] = "multisphere"
    spheres_per_rod: StrictInt = Field(default=5, description="multisphere spheres along a rod (≥ 2)")
    count: StrictInt | None = Field(default=None, description="number of grains")
    fill_height: LengthSpec | None = Field(default=None, description="settled fill height (sets count)")

    _v = field_validator("diameter", "length", "fill_height", mode="before")(classmethod(lambda cls, v: v if v is None else _parse_length(v)))


class ContactSpec(_Strict):
    """Linear spring–dashpot with Coulomb friction (the paper's model)."""

    stiffness_factor: Annotated[float, Range(10.0, 1e8, lo_open=False)] = Field(
        default=2.0e5, description="k in kn = k m_p g / d (the paper: 2e5)")
    restitution: Annotated[float, Range(0.0, 1.0)] = Field(default=0.9, description="normal coefficient of "
                                                                                      "restitution e_n")
    friction: Annotated[float, FRICTION] = Field(default=0.3, description="grain–grain Coulomb friction μ")
    wall_friction: Annotated[float, FRICTION] | None = Field(default=None,
                                                             description="grain–wall μ; default = friction")
    tangential_stiffness_ratio: Annotated[float, Range(0.0, 1.0)] = Field(default=2.0 / 7.0, description="kt / kn")
    model_revision: StrictInt | None = Field(
        default=None, description="engine 'reference' only: its contact-model revision (2: the spring alone "
        "capped at μ|F_n|, as LIGGGHTS; 3: the paper's whole tangential force capped); default: the newest. "
        "Left out of the scene's identity when not given")

    @model_serializer(mode="wrap")
    def _without_default_revision(self, handler):
        data = handler(self)
        if data.get("model_revision") is None:
            data.pop("model_revision", None)  # scenes that do not choose keep their identity (scene_hash)
        return data


class TimeSpec(_Strict):
    """Integration and phase control. Times in seconds."""

    dt_fraction: Annotated[float, DT_FRACTION] = Field(
        default=0.05, description="dt as a fraction of the binary contact time t_c")
    settle_ke_per_grain: Annotated[float, Range(0.0, 1e3)] = Field(
        default=1e-3, description="settled when KE per grain < this × m_p g d")
    max_settle_time: Annotated[float, SIM_TIME] = Field(default=3.0)
    max_discharge_time: Annotated[float, SIM_TIME] = Field(default=30.0)
    clog_time: Annotated[float, SIM_TIME] = Field(default=1.0, description="no discharge for this long → clogged, "
                                                                            "stop")
    timeseries_interval: Annotated[float, SIM_TIME] = Field(
        default=2e-3, description="sampling of discharged mass and basal force")
    dump_interval: Annotated[float, SIM_TIME] = Field(default=0.02,
                                                      description="grain/contact dumps during discharge")


class Scene(_Strict):
    """One silo discharge: geometry, grains, contact law, time control, engine, measurements."""

    name: str = "scene"
    engine: Literal[ENGINES] = "liggghts"  # type: ignore[valid-type]  # the registered engines
    seed: StrictInt = Field(default=12345, description="random seed (positive)")
    silo: SiloSpec = Field(default_factory=SiloSpec)
    grains: GrainSpec = Field(default_factory=GrainSpec)
    contact: ContactSpec = Field(default_factory=ContactSpec)
    time: TimeSpec = Field(default_factory=TimeSpec)
    measure: list[Literal["discharge", "basal_force", "grains", "contacts", "wall_contacts"]] = Field(
        default_factory=lambda: ["discharge", "basal_force", "grains"])
    gravity: Annotated[float, Range(0.0, 100.0, "m/s²")] = GRAVITY

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}", v):
            raise ValueError("must be 1–64 characters of letters, digits, '_', '.', '-' (starting with a "
                             "letter or digit)")
        return v

    @field_validator("measure")
    @classmethod
    def _unique(cls, v: list[str]) -> list[str]:
        if "discharge" not in v:
            raise ValueError("must include 'discharge' (the discharged mass also decides when a run has "
                             f"emptied or clogged); allowed: {', '.join(MEASUREMENTS)}")
        return sorted(set(v), key=MEASUREMENTS.index)

    _resolved: ResolvedScene | None = PrivateAttr(default=None)  # the derived scene, see resolve()

    @model_validator(mode="after")
    def _check(self) -> "Scene":
        self._resolved = _derive(self)  # raises ValueError with the field name on any inconsistency
        return self

    def model_copy(self, *, update: Mapping[str, Any] | None = None, deep: bool = False) -> "Scene":
        """A copy; with ``update`` (not validated, as in pydantic) its derived scene is made again when asked."""
        copy = super().model_copy(update=update, deep=deep)
        if update:
            copy._resolved = None
        return copy


# ---------------------------------------------------------------------------------------------------
# Derived quantities


def _check_length(key: str, metres: float, written: LengthSpec) -> float:
    """``metres`` if it lies within LENGTH, else ValueError naming ``key`` and the length as written."""
    if not LENGTH.contains(metres):
        shown = f"{_num(metres)} m" + (f" = {written}" if written.unit != "m" else "")
        raise ValueError(f"{key}: {LENGTH.refusal(metres, shown=shown)}")
    return metres


def resolve(scene: Scene) -> ResolvedScene:
    """All derived values of a scene (SI), computed once when the scene is validated and kept on it."""
    if scene._resolved is None:  # a copy with changed fields (Scene.model_copy) derives them again
        scene._resolved = _derive(scene)
    return scene._resolved


def _derive(scene: Scene) -> ResolvedScene:
    """All derived values of a scene, SI. Raises ValueError naming the field."""
    g = scene.grains
    d = g.diameter.value * {"m": 1.0, "mm": 1e-3}.get(g.diameter.unit, float("nan"))
    if not math.isfinite(d):
        raise ValueError(f"grains.diameter: give it in m or mm (got {g.diameter}); d* and d are defined by it")
    _check_length("grains.diameter", d, g.diameter)
    if g.shape == "sphere":
        if g.length is not None or g.aspect_ratio not in (None, 1.0):
            raise ValueError("grains.length / grains.aspect_ratio: only for shape 'rod' (a sphere has L = d)")
        L = d
    else:
        if (g.length is None) == (g.aspect_ratio is None):
            raise ValueError("grains: a rod needs exactly one of 'length' (tip to tip) or 'aspect_ratio' (L/d)")
        if g.aspect_ratio is not None:
            L = g.aspect_ratio * d
        else:
            L = g.length.to_metres({"m": 1.0, "mm": 1e-3, "d": d, "d*": float("nan"), "L": float("nan"),
                                    "D_silo": float("nan")})
            if not math.isfinite(L):
                raise ValueError(f"grains.length: give it in m, mm or d (got {g.length})")
            _check_length("grains.length", L, g.length)
        if not ASPECT_RATIO.contains(L / d):
            raise ValueError(f"grains.length: L/d {ASPECT_RATIO.refusal(L / d, '; L is tip to tip')}")
    aspect = L / d
    if g.shape == "rod" and g.representation == "multisphere" and not 2 <= g.spheres_per_rod <= 64:
        raise ValueError(f"grains.spheres_per_rod: must be within 2–64 (got {g.spheres_per_rod})")
    V = spherocylinder_volume(d, L)
    d_star = (6.0 * V / math.pi) ** (1.0 / 3.0)
    m_p = g.density * V
    scale = {"m": 1.0, "mm": 1e-3, "d": d, "d*": d_star, "L": L}

    s = scene.silo
    for key in ("diameter", "orifice_diameter"):
        if getattr(s, key).unit == "D_silo":
            raise ValueError(f"silo.{key}: unit D_silo is only for heights")
    D_silo = _check_length("silo.diameter", s.diameter.to_metres(scale), s.diameter)
    D = _check_length("silo.orifice_diameter", s.orifice_diameter.to_metres(scale), s.orifice_diameter)
    if not D < D_silo - L:
        raise ValueError(f"silo.orifice_diameter: must be < silo.diameter − L = {D_silo - L:.6g} m so the base "
                         f"has a rim a grain can rest on (got {D:.6g} m)")
    if not D > d:
        raise ValueError(f"silo.orifice_diameter: must be > the grain diameter {d:.6g} m (got {D:.6g} m)")
    if not D_silo >= 3 * L:
        raise ValueError(f"silo.diameter: must be ≥ 3 L = {3 * L:.6g} m (got {D_silo:.6g} m)")
    scale["D_silo"] = D_silo

    area = math.pi * D_silo ** 2 / 4.0
    phi_est = estimated_packing_fraction(aspect)
    if (g.count is None) == (g.fill_height is None):
        raise ValueError("grains: give exactly one of 'count' or 'fill_height'")
    if g.count is not None:
        if not 1 <= g.count <= MAX_GRAINS:
            raise ValueError(f"grains.count: must be within 1–{MAX_GRAINS} (got {g.count})")
        n = g.count
    else:
        H_fill = _check_length("grains.fill_height", g.fill_height.to_metres(scale), g.fill_height)
        n_fill = phi_est * area * H_fill / V
        if not n_fill <= MAX_GRAINS:
            raise ValueError(f"grains.fill_height: {g.fill_height} holds ≈ {n_fill:.3g} grains; at most {MAX_GRAINS} "
                             "grains are allowed (as for grains.count)")
        n = max(1, round(n_fill))
    fill_height_est = n * V / (phi_est * area)
    # Insertion happens as a loose cloud (volume fraction ≤ 0.25) above the bed; the wall must contain it.
    insert_fraction = 0.2 if g.shape == "sphere" else 0.12
    insert_height = n * V / (insert_fraction * math.pi * (D_silo / 2 - L) ** 2)
    needed_height = 1.05 * insert_height + 2 * L
    if s.height is None:
        H_silo = needed_height
    else:
        H_silo = _check_length("silo.height", s.height.to_metres(scale), s.height)
        if not H_silo > fill_height_est:
            raise ValueError(f"silo.height: the fill ({fill_height_est:.4g} m estimated) must fit below the silo "
                             f"height (got {H_silo:.4g} m)")
        H_silo = max(H_silo, needed_height)
    if not H_silo <= LENGTH.hi:
        raise ValueError(f"silo.height: {n} grains are inserted as a loose cloud {insert_height:.4g} m tall; the "
                         f"silo would exceed {_num(LENGTH.hi)} m — give fewer grains or a wider silo")

    c = scene.contact
    mu_w = c.friction if c.wall_friction is None else c.wall_friction
    gravity = scene.gravity
    kn = c.stiffness_factor * m_p * gravity / d
    kt = c.tangential_stiffness_ratio * kn
    zeta = damping_ratio(c.restitution)
    m_eff_gg, m_eff_gw = m_p / 2.0, m_p
    # LIGGGHTS hooke/stiffness (absolute_damping off): F_damp = m_eff · gamman · v_n, gamman in 1/s.
    gamman_gg = 2.0 * zeta * math.sqrt(kn / m_eff_gg)
    gamman_gw = 2.0 * zeta * math.sqrt(kn / m_eff_gw)
    t_c = contact_time(kn, m_eff_gg, c.restitution)
    # Tip contacts of rotating rods have a smaller effective mass: 1/m_eff,tip = 1/m + ℓ²/I⊥ per grain.
    if g.shape == "rod" and L > d:
        _, i_perp = rod_inertia(d, L, g.density)
        lever = (L - d) / 2.0
        m_tip = 1.0 / (1.0 / m_p + lever * lever / i_perp)
        tip_factor = math.sqrt(m_eff_gg / (m_tip / 2.0))
    else:
        tip_factor = 1.0
    t_c_min = t_c / tip_factor

    t = scene.time
    dt_fraction = Range(DT_FRACTION.lo, DT_FRACTION.hi / tip_factor)
    if not dt_fraction.contains(t.dt_fraction):
        raise ValueError(f"time.dt_fraction: {dt_fraction.refusal(t.dt_fraction)} — dt ≤ t_c,min/10 with the "
                         f"tip-contact time t_c,min = t_c/{tip_factor:.3g}")
    dt = t.dt_fraction * t_c
    in_steps = f" — at most {MAX_STEPS} steps of dt = {dt:.4g} s"
    phase = Range(0.0, MAX_STEPS * dt, "s")
    interval = Range(dt, MAX_STEPS * dt, "s", lo_open=False)  # at least one step
    for key, allowed in (("max_settle_time", phase), ("max_discharge_time", phase), ("clog_time", phase),
                         ("timeseries_interval", interval), ("dump_interval", interval)):
        if not allowed.contains(getattr(t, key)):
            raise ValueError(f"time.{key}: {allowed.refusal(getattr(t, key), in_steps)}")
    if not 1 <= scene.seed < 2 ** 31:
        raise ValueError(f"seed: must be within 1–2147483647 (got {scene.seed})")
    if scene.grains.representation == "exact" and scene.engine != "reference":
        raise ValueError("grains.representation: 'exact' spherocylinders run only with engine 'reference'")
    if c.model_revision is not None and scene.engine != "reference":
        raise ValueError("contact.model_revision: only for engine 'reference' (LIGGGHTS and LAMMPS run their own "
                         "fixed contact law)")

    m_Dsilo = phi_est * g.density * area * D_silo
    return ResolvedScene(
        silo=ResolvedSilo(diameter_m=D_silo, height_m=H_silo, orifice_diameter_m=D, base_z_m=0.0,
                          D_over_d_star=D / d_star, Dsilo_over_D=D_silo / D),
        grains=ResolvedGrains(shape=g.shape, diameter_m=d, length_m=L, aspect_ratio=aspect, d_star_m=d_star,
                              volume_m3=V, mass_kg=m_p, density_kg_m3=g.density,
                              representation=g.representation if g.shape == "rod" else "sphere",
                              spheres_per_rod=g.spheres_per_rod if g.shape == "rod" else 1, count=n,
                              fill_height_estimate_m=fill_height_est, packing_fraction_estimate=phi_est,
                              insert_height_m=insert_height),
        contact=ResolvedContact(kn_N_per_m=kn, kt_N_per_m=kt, restitution=c.restitution, damping_ratio=zeta,
                                gamman_grain_grain_per_s=gamman_gg, gamman_grain_wall_per_s=gamman_gw,
                                friction=c.friction, wall_friction=mu_w, stiffness_factor=c.stiffness_factor),
        time=ResolvedTime(contact_time_s=t_c, contact_time_min_s=t_c_min, dt_s=dt,
                          steps_per_contact=1.0 / t.dt_fraction),
        m_Dsilo_estimate_kg=m_Dsilo, W_Dsilo_estimate_N=m_Dsilo * gravity, gravity_m_per_s2=gravity)


# ---------------------------------------------------------------------------------------------------
# Loading, error messages, identity


def _format_validation_error(err: ValidationError, source: str) -> str:
    lines = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"] if not str(p).startswith("function-"))
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] == "extra_forbidden":
            parent, key = (loc.rsplit(".", 1) + [""])[:2] if "." in loc else ("", loc)
            model = _model_at(parent)
            allowed = sorted(model.model_fields) if model else []
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            lines.append(f"{loc}: unknown key{hint} (allowed: {', '.join(allowed)})")
        elif e["type"] == "literal_error":
            lines.append(f"{loc}: {e.get('input')!r} is not allowed; {msg}")
        elif loc:
            inp = e.get("input")
            shown = "" if isinstance(inp, dict) or e["type"] == "value_error" else f" (got {inp!r})"
            lines.append(f"{loc}: {msg}{shown}")
        else:
            lines.append(msg)
    return f"{source}: " + "; ".join(lines)


def _model_at(path: str) -> type[BaseModel] | None:
    model: type[BaseModel] = Scene
    for part in filter(None, path.split(".")):
        field = model.model_fields.get(part)
        if field is None:
            return None
        ann = field.annotation
        candidates = [ann] + list(getattr(ann, "__args__", ()))
        sub = next((a for a in candidates if isinstance(a, type) and issubclass(a, BaseModel)), None)
        if sub is None:
            return None
        model = sub
    return model


def scene_from_dict(data: Any, source: str = "scene") -> Scene:
    """Validate a mapping into a Scene; any problem raises InputError with one readable message."""
    if not isinstance(data, dict):
        raise InputError(f"{source}: the top level must be a mapping of scene keys (got {type(data).__name__})")
    try:
        return Scene.model_validate(data)
    except ValidationError as err:
        raise InputError(_format_validation_error(err, source)) from None


def load_scene(path: str | Path) -> Scene:
    """Load and validate a scene YAML file."""
    return scene_from_dict(load_yaml_mapping(path), source=str(path))


def canonical_scene(scene: Scene) -> dict[str, Any]:
    """The scene as plain JSON data with every default filled in (key order irrelevant)."""
    return json.loads(scene.model_dump_json())


def _rounded(x: Any) -> Any:
    if isinstance(x, float):
        return float(f"{x:.12g}")
    if isinstance(x, dict):
        return {k: _rounded(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_rounded(v) for v in x]
    return x


def scene_hash(scene: Scene) -> str:
    """Identity of a run: SHA-256 (16 hex digits) of the canonical resolved scene.

    Physical values are hashed after unit resolution (so "50 mm" and 0.05 are the same run) and rounded
    to 12 significant digits; the scene's name is not part of its identity.
    """
    data = canonical_scene(scene)
    data.pop("name", None)
    for part in ("silo", "grains"):
        data.pop(part)
    data["resolved"] = resolve(scene).to_json_dict()
    text = json.dumps(_rounded(data), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
