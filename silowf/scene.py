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
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import (BaseModel, ConfigDict, Field, ValidationError, field_validator, model_serializer,
                      model_validator)

from .errors import InputError

GRAVITY = 9.8  # m/s², the paper's value
MEASUREMENTS = ("discharge", "basal_force", "grains", "contacts", "wall_contacts")
ENGINES = ("liggghts", "lammps", "reference")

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
        return LengthSpec(value=float(v), unit="m")
    if isinstance(v, str):
        m = _LENGTH_RE.match(v)
        if not m:
            raise ValueError(
                f"{v!r} is not a length; write a number (metres) or '<number> <unit>' with unit in "
                "m, mm, d*, d, L, D_silo")
        return LengthSpec(value=float(m.group(1)), unit=m.group(2) or "m")
    raise ValueError("a length must be a number (metres) or a string like '12 d*'")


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
    aspect_ratio: float | None = Field(default=None, description="L/d, tip to tip; alternative to length")
    density: float = Field(default=1120.0, description="kg/m³")
    representation: Literal["multisphere", "superquadric", "exact"] = "multisphere"
    spheres_per_rod: int = Field(default=5, description="multisphere spheres along a rod (≥ 2)")
    count: int | None = Field(default=None, description="number of grains")
    fill_height: LengthSpec | None = Field(default=None, description="settled fill height (sets count)")

    _v = field_validator("diameter", "length", "fill_height", mode="before")(classmethod(lambda cls, v: v if v is None else _parse_length(v)))


class ContactSpec(_Strict):
    """Linear spring–dashpot with Coulomb friction (the paper's model)."""

    stiffness_factor: float = Field(default=2.0e5, description="k in kn = k m_p g / d")
    restitution: float = Field(default=0.9, description="normal coefficient of restitution e_n")
    friction: float = Field(default=0.3, description="grain–grain Coulomb friction μ")
    wall_friction: float | None = Field(default=None, description="grain–wall μ; default = friction")
    tangential_stiffness_ratio: float = Field(default=2.0 / 7.0, description="kt / kn")


class TimeSpec(_Strict):
    """Integration and phase control. Times in seconds."""

    dt_fraction: float = Field(default=0.05, description="dt as a fraction of the binary contact time t_c")
    settle_ke_per_grain: float = Field(default=1e-3, description="settled when KE per grain < this × m_p g d")
    max_settle_time: float = Field(default=3.0)
    max_discharge_time: float = Field(default=30.0)
    clog_time: float = Field(default=1.0, description="no discharge for this long → clogged, stop")
    timeseries_interval: float = Field(default=2e-3, description="sampling of discharged mass and basal force")
    dump_interval: float = Field(default=0.02, description="grain/contact dumps during discharge")


class Scene(_Strict):
    """One silo discharge: geometry, grains, contact law, time control, engine, measurements."""

    name: str = "scene"
    engine: Literal["liggghts", "lammps", "reference"] = "liggghts"
    seed: int = Field(default=12345, description="random seed (positive)")
    silo: SiloSpec = Field(default_factory=SiloSpec)
    grains: GrainSpec = Field(default_factory=GrainSpec)
    contact: ContactSpec = Field(default_factory=ContactSpec)
    time: TimeSpec = Field(default_factory=TimeSpec)
    measure: list[Literal["discharge", "basal_force", "grains", "contacts", "wall_contacts"]] = Field(
        default_factory=lambda: ["discharge", "basal_force", "grains"])
    gravity: float = GRAVITY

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

    @model_validator(mode="after")
    def _check(self) -> "Scene":
        resolve(self)  # raises ValueError with the field name on any inconsistency
        return self


# ---------------------------------------------------------------------------------------------------
# Derived quantities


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


def resolve(scene: Scene) -> dict[str, Any]:
    """All derived values of a scene, SI, as a JSON-ready dict. Raises ValueError naming the field."""
    g = scene.grains
    d = g.diameter.value * {"m": 1.0, "mm": 1e-3}.get(g.diameter.unit, float("nan"))
    if not math.isfinite(d):
        raise ValueError(f"grains.diameter: give it in m or mm (got {g.diameter}); d* and d are defined by it")
    if not d > 0:
        raise ValueError(f"grains.diameter: must be > 0 m (got {d:g})")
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
        if not L / d >= 1.0:
            raise ValueError(f"grains.length: L/d must be ≥ 1 (got L/d = {L / d:g}); L is tip to tip")
        if L / d > 20.0:
            raise ValueError(f"grains.length: L/d must be ≤ 20 (got {L / d:g})")
    aspect = L / d
    if not 100.0 <= g.density <= 2.0e4:
        raise ValueError(f"grains.density: must be within 100–20000 kg/m³ (got {g.density:g})")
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
    D_silo = s.diameter.to_metres(scale)
    D = s.orifice_diameter.to_metres(scale)
    if not D_silo > 0:
        raise ValueError(f"silo.diameter: must be > 0 (got {D_silo:g} m)")
    if not D > 0:
        raise ValueError(f"silo.orifice_diameter: must be > 0 (got {D:g} m)")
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
        if not 1 <= g.count <= 2_000_000:
            raise ValueError(f"grains.count: must be within 1–2000000 (got {g.count})")
        n = g.count
    else:
        H_fill = g.fill_height.to_metres(scale)
        if not H_fill > 0:
            raise ValueError(f"grains.fill_height: must be > 0 (got {H_fill:g} m)")
        n = max(1, round(phi_est * area * H_fill / V))
    fill_height_est = n * V / (phi_est * area)
    # Insertion happens as a loose cloud (volume fraction ≤ 0.25) above the bed; the wall must contain it.
    insert_fraction = 0.2 if g.shape == "sphere" else 0.12
    insert_height = n * V / (insert_fraction * math.pi * (D_silo / 2 - L) ** 2)
    needed_height = 1.05 * insert_height + 2 * L
    if s.height is None:
        H_silo = needed_height
    else:
        H_silo = s.height.to_metres(scale)
        if not H_silo > fill_height_est:
            raise ValueError(f"silo.height: the fill ({fill_height_est:.4g} m estimated) must fit below the silo "
                             f"height (got {H_silo:.4g} m)")
        H_silo = max(H_silo, needed_height)

    c = scene.contact
    if not 0.0 < c.restitution <= 1.0:
        raise ValueError(f"contact.restitution: must be within (0, 1] (got {c.restitution:g})")
    if not 10.0 <= c.stiffness_factor <= 1e8:
        raise ValueError(f"contact.stiffness_factor: must be within 10–1e8 (got {c.stiffness_factor:g}); "
                         "the paper uses 2e5")
    mu_w = c.friction if c.wall_friction is None else c.wall_friction
    for key, val in (("friction", c.friction), ("wall_friction", mu_w)):
        if not 0.0 <= val <= 2.0:
            raise ValueError(f"contact.{key}: must be within 0–2 (got {val:g})")
    if not 0.0 < c.tangential_stiffness_ratio <= 1.0:
        raise ValueError(f"contact.tangential_stiffness_ratio: must be within (0, 1] (got "
                         f"{c.tangential_stiffness_ratio:g})")
    gravity = scene.gravity
    if not 0.0 < gravity <= 100.0:
        raise ValueError(f"gravity: must be within (0, 100] m/s² (got {gravity:g})")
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
    dt_max_fraction = 0.1 / tip_factor
    if not 0.0 < t.dt_fraction <= dt_max_fraction:
        raise ValueError(f"time.dt_fraction: must be within (0, {dt_max_fraction:.4g}] — dt ≤ t_c,min/10 with the "
                         f"tip-contact time t_c,min = t_c/{tip_factor:.3g} (got {t.dt_fraction:g})")
    dt = t.dt_fraction * t_c
    for key in ("max_settle_time", "max_discharge_time", "clog_time", "timeseries_interval", "dump_interval",
                "settle_ke_per_grain"):
        if not getattr(t, key) > 0:
            raise ValueError(f"time.{key}: must be > 0 (got {getattr(t, key):g})")
    if t.timeseries_interval < dt or t.dump_interval < dt:
        raise ValueError(f"time.timeseries_interval/dump_interval: must be ≥ dt = {dt:.3g} s")
    if not 1 <= scene.seed < 2 ** 31:
        raise ValueError(f"seed: must be within 1–2147483647 (got {scene.seed})")
    if scene.grains.representation == "exact" and scene.engine != "reference":
        raise ValueError("grains.representation: 'exact' spherocylinders run only with engine 'reference'")

    m_Dsilo = phi_est * g.density * area * D_silo
    return {
        "silo": {"diameter_m": D_silo, "height_m": H_silo, "orifice_diameter_m": D, "base_z_m": 0.0,
                 "D_over_d_star": D / d_star, "Dsilo_over_D": D_silo / D},
        "grains": {"shape": g.shape, "diameter_m": d, "length_m": L, "aspect_ratio": aspect,
                   "d_star_m": d_star, "volume_m3": V, "mass_kg": m_p, "density_kg_m3": g.density,
                   "representation": g.representation if g.shape == "rod" else "sphere",
                   "spheres_per_rod": g.spheres_per_rod if g.shape == "rod" else 1,
                   "count": n, "fill_height_estimate_m": fill_height_est,
                   "packing_fraction_estimate": phi_est, "insert_height_m": insert_height},
        "contact": {"kn_N_per_m": kn, "kt_N_per_m": kt, "restitution": c.restitution,
                    "damping_ratio": zeta, "gamman_grain_grain_per_s": gamman_gg,
                    "gamman_grain_wall_per_s": gamman_gw, "friction": c.friction, "wall_friction": mu_w,
                    "stiffness_factor": c.stiffness_factor},
        "time": {"contact_time_s": t_c, "contact_time_min_s": t_c_min, "dt_s": dt,
                 "steps_per_contact": 1.0 / t.dt_fraction},
        "m_Dsilo_estimate_kg": m_Dsilo,
        "W_Dsilo_estimate_N": m_Dsilo * gravity,
        "gravity_m_per_s2": gravity,
    }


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


def load_yaml_mapping(path: str | Path) -> Any:
    """Read a YAML file safely (no tags, no code); errors name the file."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as e:
        raise InputError(f"{p}: cannot read ({e.strerror})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise InputError(f"{p}: not UTF-8 text (byte {e.start})") from None
    if not text.strip():
        raise InputError(f"{p}: the file is empty")
    if "&" in text and "*" in text:
        # Aliases make 'billion laughs' bombs possible; scenes never need them.
        loader = yaml.SafeLoader(text)
        try:
            while loader.check_event():
                ev = loader.get_event()
                if isinstance(ev, yaml.AliasEvent):
                    raise InputError(f"{p}: YAML aliases (*name) are not allowed in silowf files")
        except yaml.YAMLError as e:
            raise InputError(f"{p}: invalid YAML: {e}") from None
        finally:
            loader.dispose()
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise InputError(f"{p}: invalid YAML: {' '.join(str(e).split())}") from None
    if data is None:
        raise InputError(f"{p}: the file is empty (no YAML content)")
    return data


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
    data["resolved"] = resolve(scene)
    text = json.dumps(_rounded(data), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
