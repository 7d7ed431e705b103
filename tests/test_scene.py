"""Scene model: derived values against hand-computed numbers, validation messages, identity hash."""

from __future__ import annotations

import math

import pytest

from silowf.errors import InputError
from silowf.physics import damping_ratio, rod_inertia, spherocylinder_volume
from silowf.scene import load_scene, resolve, scene_from_dict, scene_hash

BASE = {"grains": {"count": 100}}


def scene(**parts):
    data = {"grains": {"count": 100}}
    for k, v in parts.items():
        data.setdefault(k, {}).update(v) if isinstance(v, dict) else data.__setitem__(k, v)
    return scene_from_dict(data)


def test_paper_table_of_derived_values():
    # physics.md table: d = 2.4 mm, ρ = 1120 kg/m³; d*, m_p, kn = 2e5 m g/d
    expected = {1: (2.400e-3, 8.11e-6, 6.6e3), 2: (3.257e-3, 20.3e-6, 16.6e3), 3: (3.810e-3, 32.4e-6, 26.5e3),
                4.5: (4.421e-3, 50.7e-6, 41.4e3), 6.1: (4.927e-3, 70.1e-6, 57.3e3)}
    for ar, (d_star, m_p, kn) in expected.items():
        g = {"shape": "sphere", "count": 10} if ar == 1 else {"shape": "rod", "aspect_ratio": ar, "count": 10}
        r = resolve(scene_from_dict({"grains": g, "silo": {"diameter": 0.144, "orifice_diameter": 0.05}}))
        assert r.grains.d_star_m == pytest.approx(d_star, rel=1e-3)
        assert r.grains.mass_kg == pytest.approx(m_p, rel=5e-3)
        assert r.contact.kn_N_per_m == pytest.approx(kn, rel=5e-3)


def test_contact_time_is_shape_independent_and_matches_notes():
    # kn ∝ m_p ⇒ t_c = π √(m/2 / kn) √(1 + ln²e/π²) ≈ 77.7 µs for every shape (physics.md)
    for g in ({"shape": "sphere"}, {"shape": "rod", "aspect_ratio": 6.1}):
        r = resolve(scene_from_dict({"grains": {**g, "count": 10}}))
        assert r.time.contact_time_s == pytest.approx(77.7e-6, rel=2e-3)


def test_damping_gives_restitution_for_both_pair_masses():
    for e in (0.1, 0.5, 0.9, 0.99):
        z = damping_ratio(e)
        assert math.exp(-z * math.pi / math.sqrt(1 - z * z)) == pytest.approx(e, rel=1e-12)
    r = resolve(scene())
    c = r.contact
    m = r.grains.mass_kg
    # ζ = gamman m_eff / (2 √(kn m_eff)) must be the same for m_eff = m/2 (grain–grain) and m (wall)
    z_gg = c.gamman_grain_grain_per_s * (m / 2) / (2 * math.sqrt(c.kn_N_per_m * m / 2))
    z_gw = c.gamman_grain_wall_per_s * m / (2 * math.sqrt(c.kn_N_per_m * m))
    assert z_gg == pytest.approx(z_gw, rel=1e-12) == pytest.approx(damping_ratio(0.9), rel=1e-12)


def test_rod_inertia_limits():
    d, rho = 1e-3, 1000.0
    # sphere limit: 2/5 m r² about every axis
    ia, ip = rod_inertia(d, d, rho)
    m = rho * spherocylinder_volume(d, d)
    assert ia == pytest.approx(0.4 * m * (d / 2) ** 2, rel=1e-12)
    assert ip == pytest.approx(ia, rel=1e-12)
    # long thin limit: I⊥ → m L²/12
    L = 200 * d
    ia, ip = rod_inertia(d, L, rho)
    assert ip == pytest.approx(rho * spherocylinder_volume(d, L) * L ** 2 / 12, rel=2e-2)


def test_lengths_in_grain_units():
    s = scene_from_dict({"grains": {"shape": "rod", "aspect_ratio": 3, "count": 10},
                         "silo": {"diameter": "12 d*", "orifice_diameter": "5 d*"}})
    r = resolve(s)
    assert r.silo.diameter_m == pytest.approx(12 * r.grains.d_star_m)
    assert r.silo.D_over_d_star == pytest.approx(5.0)
    s2 = scene_from_dict({"grains": {"shape": "rod", "length": "7.2 mm", "count": 10},
                          "silo": {"diameter": "12 d*", "orifice_diameter": "5 d*"}})
    assert scene_hash(s) == scene_hash(s2)  # same physics, different spelling


def test_fill_height_sets_count():
    s = scene_from_dict({"grains": {"fill_height": "1 D_silo"}, "silo": {"diameter": "20 d*",
                                                                           "orifice_diameter": "6 d*"}})
    r = resolve(s)
    g = r.grains
    phi_vol = g.count * g.volume_m3 / (math.pi * r.silo.diameter_m ** 2 / 4 * r.silo.diameter_m)
    assert phi_vol == pytest.approx(g.packing_fraction_estimate, rel=2e-2)


@pytest.mark.parametrize("data, fragment", [
    ({"grains": {"count": 10, "shap": "rod"}}, "grains.shap: unknown key; did you mean 'shape'?"),
    ({"grains": {"count": 10}, "silo": {"orifice_diameter": 0.2}}, "silo.orifice_diameter: must be <"),
    ({"grains": {"count": 10}, "silo": {"diameter": -1}},
     "silo.diameter: must be finite and within [1e-06, 1000] m (got -1 m)"),
    ({"grains": {"count": 10, "shape": "rod", "aspect_ratio": 0.5}},
     "grains.aspect_ratio: must be finite and within [1, 20] (got 0.5)"),
    ({"grains": {"count": 10}, "time": {"dt_fraction": 0.5}}, "time.dt_fraction: must be finite and within (0, 0.1]"),
    ({"grains": {"count": 10, "shape": "rod", "aspect_ratio": 6}, "time": {"dt_fraction": 0.09}},
     "tip-contact time"),
    ({"grains": {"count": "many"}}, "grains.count"),
    ({"grains": {}}, "exactly one of 'count' or 'fill_height'"),
    ({"grains": {"count": 10}, "engine": "foo"}, "engine: 'foo' is not allowed"),
    ({"grains": {"count": 10}, "contact": {"restitution": 1.5}},
     "contact.restitution: must be finite and within (0, 1]"),
    ({"grains": {"count": 10}, "measure": ["grains"]}, "measure: must include 'discharge'"),
    ({"grains": {"count": 10}, "name": "a\nshell rm -rf /"}, "name: must be 1–64 characters"),
    ({"grains": {"count": 10}, "silo": {"diameter": "12 furlongs"}}, "is not a length"),
])
@pytest.mark.bad_input
def test_bad_input_names_the_field(data, fragment):
    with pytest.raises(InputError) as err:
        scene_from_dict(data)
    assert fragment in str(err.value)


def test_hash_ignores_key_order_number_format_and_name():
    a = scene_from_dict({"name": "a", "seed": 7, "grains": {"count": 100, "density": 1120}})
    b = scene_from_dict({"grains": {"density": 1.12e3, "count": 100}, "seed": 7, "name": "b"})
    assert scene_hash(a) == scene_hash(b)
    c = scene_from_dict({"seed": 8, "grains": {"count": 100}})
    d = scene_from_dict({"seed": 7, "grains": {"count": 101}})
    assert len({scene_hash(a), scene_hash(c), scene_hash(d)}) == 3


@pytest.mark.bad_input
def test_yaml_safety(tmp_path):
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text('a: &a ["x","x"]\nb: &b [*a,*a]\nc: [*b,*b]\n')
    with pytest.raises(InputError, match="aliases"):
        load_scene(bomb)
    tag = tmp_path / "tag.yaml"
    tag.write_text("grains: !!python/object/apply:os.system ['echo hi']\n")
    with pytest.raises(InputError, match="invalid YAML"):
        load_scene(tag)
    empty = tmp_path / "empty.yaml"
    empty.write_text("   \n")
    with pytest.raises(InputError, match="empty"):
        load_scene(empty)
    binary = tmp_path / "bin.yaml"
    binary.write_bytes(b"name: \xff\xfe\n")
    with pytest.raises(InputError, match="not UTF-8"):
        load_scene(binary)


def test_shipped_scenes_load(scene_path):
    for name in ("ci-spheres", "ci-rods", "demo-rods"):
        load_scene(scene_path(name))


# ---------------------------------------------------------------------------------------------------
# Issue #19: non-finite and absurd numbers, booleans as numbers, hostile files


def _number_fields(model=None, prefix=""):
    """(dotted key, kind) of every int and float field of the scene model, sub-models included."""
    from typing import Annotated, get_args, get_origin

    from pydantic import BaseModel

    from silowf.scene import LengthSpec, Scene

    model = model or Scene
    for name, f in model.model_fields.items():
        kinds = {get_args(k)[0] if get_origin(k) is Annotated else k for k in (f.annotation, *get_args(f.annotation))}
        sub = next((k for k in kinds if isinstance(k, type) and issubclass(k, BaseModel) and k is not LengthSpec), None)
        if sub is not None:
            yield from _number_fields(sub, f"{prefix}{name}.")
        elif float in kinds or int in kinds:
            yield f"{prefix}{name}", float if float in kinds else int


NUMBER_FIELDS = list(_number_fields())


def _with(key: str, value) -> dict:
    data = {"grains": {"count": 10}}
    *parents, last = key.split(".")
    node = data
    for p in parents:
        node = node.setdefault(p, {})
    node[last] = value
    return data


def test_number_fields_are_all_found():
    assert {k for k, t in NUMBER_FIELDS if t is float} >= {
        "gravity", "grains.density", "grains.aspect_ratio", "contact.friction", "contact.wall_friction",
        "time.max_discharge_time", "time.clog_time", "time.settle_ke_per_grain", "time.timeseries_interval",
        "time.dump_interval", "time.dt_fraction", "time.max_settle_time"}
    assert {k for k, t in NUMBER_FIELDS if t is int} == {"seed", "grains.count", "grains.spheres_per_rod",
                                                       "contact.model_revision"}


@pytest.mark.bad_input
@pytest.mark.parametrize("key", [k for k, t in NUMBER_FIELDS if t is float])
@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan, 1e200])
def test_every_float_field_must_be_finite_and_in_range(key, value):
    with pytest.raises(InputError) as err:
        scene_from_dict(_with(key, value))
    msg = str(err.value)
    assert f"{key}: must be finite and within " in msg and f"(got {value:.6g})" in msg, msg
    assert msg.count("\n") == 0


@pytest.mark.bad_input
@pytest.mark.parametrize("key", [k for k, _ in NUMBER_FIELDS])
@pytest.mark.parametrize("value", [True, False])
def test_no_number_field_takes_a_boolean(key, value):
    with pytest.raises(InputError) as err:
        scene_from_dict(_with(key, value))
    assert f"{key}: " in str(err.value) and f"(got {value})" in str(err.value)


@pytest.mark.bad_input
@pytest.mark.parametrize("key", ["silo.diameter", "silo.orifice_diameter", "silo.height", "grains.diameter"])
@pytest.mark.parametrize("value", [math.inf, "1e400 mm", 1e200, -1.0, 1e-300])
def test_every_length_is_finite_and_in_range(key, value):
    with pytest.raises(InputError, match=rf"{key}: .*(must be finite and within|a length must be finite)"):
        scene_from_dict(_with(key, value))


@pytest.mark.bad_input
@pytest.mark.parametrize("key", ["max_settle_time", "max_discharge_time", "clog_time", "timeseries_interval",
                                 "dump_interval"])
def test_every_phase_and_interval_fits_in_int32_steps(key):
    from silowf.scene import MAX_STEPS

    stiff = {"grains": {"count": 10}, "contact": {"stiffness_factor": 1e8}}
    dt = resolve(scene_from_dict(stiff)).time.dt_s
    ok = {"max_settle_time": 1.0, "max_discharge_time": 1.0, "clog_time": 0.5, "timeseries_interval": 0.002,
          "dump_interval": 0.02}
    at_limit = {**ok, key: MAX_STEPS * dt}
    resolve(scene_from_dict({**stiff, "time": at_limit}))
    with pytest.raises(InputError, match=rf"time.{key}: must be finite and within .* at most {MAX_STEPS} steps"):
        scene_from_dict({**stiff, "time": {**ok, key: MAX_STEPS * dt * 1.001}})


@pytest.mark.bad_input
def test_grain_cap_applies_to_a_fill_height():
    from silowf.scene import MAX_GRAINS

    def count(fill):
        return resolve(scene_from_dict({"grains": {"fill_height": fill}})).grains.count

    per_metre = count("1 m")
    assert count(f"{0.99 * MAX_GRAINS / per_metre} m") <= MAX_GRAINS
    with pytest.raises(InputError, match=f"grains.fill_height: .* at most {MAX_GRAINS} grains"):
        count(f"{1.01 * MAX_GRAINS / per_metre} m")
    with pytest.raises(InputError, match="grains.fill_height: must be finite and within"):
        count("1e9 D_silo")


def test_strings_in_yaml_exponent_form_are_still_numbers():
    # YAML 1.1 reads 2e5 (no dot) as a string; it is a number as before
    assert scene_from_dict(_with("contact.stiffness_factor", "2e5")).contact.stiffness_factor == 2e5


@pytest.mark.bad_input
def test_deep_nesting_size_limit_and_duplicate_keys(tmp_path):
    from silowf.yamlfile import MAX_FILE_BYTES, MAX_YAML_DEPTH, load_yaml_mapping

    f = tmp_path / "s.yaml"
    f.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(InputError, match=f"nested deeper than {MAX_YAML_DEPTH} levels"):
        load_scene(f)
    f.write_text("[" * MAX_YAML_DEPTH + "]" * MAX_YAML_DEPTH)
    load_yaml_mapping(f)
    f.write_text("a:\n" + "".join(" " * i + "b:\n" for i in range(1, MAX_YAML_DEPTH + 1)))
    with pytest.raises(InputError, match="nested deeper"):
        load_yaml_mapping(f)
    head = "grains: {count: 10}\n#"
    f.write_text(head + "x" * (MAX_FILE_BYTES - len(head) - 1) + "\n")
    assert f.stat().st_size == MAX_FILE_BYTES
    load_scene(f)
    f.write_text(head + "x" * (MAX_FILE_BYTES - len(head)) + "\n")
    with pytest.raises(InputError, match=f"larger than {MAX_FILE_BYTES} bytes"):
        load_scene(f)
    f.write_text("grains: {count: 10}\ncontact: {friction: 0.2}\ncontact: {friction: 0.9}\n")
    with pytest.raises(InputError, match="key 'contact' is given twice in one mapping .line 3."):
        load_scene(f)
    f.write_text("grains: {count: 10, 'count': 11}\n")  # the same key, quoted
    with pytest.raises(InputError, match="key 'count' is given twice"):
        load_scene(f)


@pytest.mark.bad_input
@pytest.mark.parametrize("kind", ["directory", "fifo", "dev-zero", "symlink-to-dev-zero"])
@pytest.mark.parametrize("verb", ["run", "render"])
def test_special_files_are_refused_before_reading(kind, verb, tmp_path, capsys):
    import os

    from refusal import assert_refused

    path = {"directory": tmp_path / "d.yaml", "fifo": tmp_path / "f.yaml", "dev-zero": "/dev/zero",
            "symlink-to-dev-zero": tmp_path / "z.yaml"}[kind]
    if kind == "directory":
        path.mkdir()
    elif kind == "fifo":
        os.mkfifo(path)  # no writer: opening it for reading would block
    elif kind == "symlink-to-dev-zero":
        path.symlink_to("/dev/zero")
    what = {"directory": "a directory", "fifo": "a FIFO"}.get(kind, "a device")
    # watch only the output folder: refusal.snapshot would itself block reading the FIFO
    assert_refused([verb, path, "-o", tmp_path / "out"], f"{path}: not a regular file ({what})", capsys,
                   watch=[tmp_path / "out"])
