"""The derived scene (silowf.resolved): typed and frozen, computed once per scene, written as
scene.resolved.json with its keys and values unchanged, and read back checked (exit 2 naming file and field)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from silowf import scene as scene_module
from silowf.engines.lammps.deck import render_input
from silowf.errors import InputError
from silowf.engines.reference import ReferenceAdapter
from silowf.engines.liggghts.deck import render_deck
from silowf.resolved import ResolvedRecord, RunMeta, load_resolved, load_run_meta
from silowf.scene import canonical_scene, load_scene, resolve, scene_from_dict, scene_hash

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data" / "liggghts"
RODS = {"name": "rods", "seed": 5, "silo": {"diameter": "10 d*", "orifice_diameter": "5 d*"},
        "grains": {"shape": "rod", "aspect_ratio": 2, "spheres_per_rod": 4, "count": 40},
        "contact": {"stiffness_factor": 2.0e4}, "time": {"dt_fraction": 0.04}}


def _rods(**changes) -> dict:
    data = json.loads(json.dumps(RODS))
    for key, value in changes.items():
        if isinstance(value, dict):
            data[key].update(value)
        else:
            data[key] = value
    return data


def _write(engine: str, data: dict, directory: Path) -> ResolvedRecord:
    """The engine's own input writer (no engine binary needed); returns the record it wrote."""
    scene = scene_from_dict(data)
    if engine == "liggghts":
        return render_deck(scene, directory).resolved
    if engine == "lammps":
        return render_input(scene, directory)
    directory.mkdir(parents=True)
    return ReferenceAdapter().prepare(scene, directory, 1)


def test_derived_once_per_scene_and_frozen(monkeypatch):
    calls = []
    derive = scene_module._derive
    monkeypatch.setattr(scene_module, "_derive", lambda s: calls.append(s) or derive(s))
    s = scene_from_dict(_rods())
    assert len(calls) == 1  # the validator derives it, once
    r = resolve(s)
    assert resolve(s) is r and scene_hash(s) == scene_hash(s) and len(calls) == 1
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.grains.count = 3  # type: ignore[misc]
    # a copy with changed fields (not validated by pydantic) derives them again, the original keeps its own
    lighter = s.model_copy(update={"gravity": 4.9})
    assert resolve(lighter).gravity_m_per_s2 == 4.9 and resolve(lighter).contact.kn_N_per_m == pytest.approx(
        r.contact.kn_N_per_m / 2, rel=1e-12)
    assert resolve(s) is r and r.gravity_m_per_s2 == 9.8 and len(calls) == 2
    assert resolve(s.model_copy()) is r


def test_json_dict_has_the_contract_keys_in_order():
    r = resolve(scene_from_dict(_rods()))
    d = r.to_json_dict()
    assert list(d) == ["silo", "grains", "contact", "time", "m_Dsilo_estimate_kg", "W_Dsilo_estimate_N",
                       "gravity_m_per_s2"]
    assert list(d["grains"]) == ["shape", "diameter_m", "length_m", "aspect_ratio", "d_star_m", "volume_m3",
                                 "mass_kg", "density_kg_m3", "representation", "spheres_per_rod", "count",
                                 "fill_height_estimate_m", "packing_fraction_estimate", "insert_height_m"]
    assert d["grains"]["mass_kg"] == r.grains.mass_kg and d["W_Dsilo_estimate_N"] == r.W_Dsilo_estimate_N
    assert d["silo"]["D_over_d_star"] == pytest.approx(5.0) and d["grains"]["spheres_per_rod"] == 4


@pytest.mark.parametrize("engine, data", [
    ("liggghts", _rods()),
    ("liggghts", _rods(grains={"representation": "superquadric"})),
    ("liggghts", _rods(grains={"shape": "sphere", "aspect_ratio": None})),
    ("lammps", _rods()),
    ("reference", _rods(engine="reference", grains={"representation": "exact"})),
    ("reference", _rods(engine="reference", contact={"model_revision": 2})),
], ids=["liggghts-multisphere", "liggghts-superquadric", "liggghts-spheres", "lammps-rods", "reference-exact",
        "reference-revision-2"])
def test_record_reads_back_to_the_same_bytes(tmp_path, engine, data):
    written = _write(engine, data, tmp_path / "d")
    path = tmp_path / "d" / "scene.resolved.json"
    text = path.read_text()
    back = load_resolved(path)
    assert back == written
    assert json.dumps(back.to_json_dict(), indent=1) + "\n" == text
    assert back.scene == canonical_scene(scene_from_dict(data)) and back.scene_hash == scene_hash(scene_from_dict(data))


@pytest.mark.parametrize("run", ["spheres", "rods"])
def test_committed_run_records_read_back_unchanged(run):
    path = DATA / run / "scene.resolved.json"
    back = load_resolved(path)
    assert back.to_json_dict() == json.loads(path.read_text())
    assert json.dumps(back.to_json_dict()) == json.dumps(json.loads(path.read_text()))  # key order too


def test_spheres_per_rod_keeps_its_two_meanings_apart(tmp_path):
    """The scene's multisphere count (derived scene, scene_hash) vs the atoms a grain has in the dumps (the
    record; the file's grains.spheres_per_rod, which the runner divides atom counts by)."""
    cases = {"liggghts": (_rods(), 4), "superquadric": (_rods(grains={"representation": "superquadric"}), 1),
             "reference": (_rods(engine="reference"), 1), "lammps": (_rods(), 4)}
    for name, (data, atoms) in cases.items():
        rec = _write("liggghts" if name == "superquadric" else name, data, tmp_path / name)
        derived = resolve(scene_from_dict(data)).to_json_dict()  # what scene_hash hashes
        assert rec.grains.spheres_per_rod == 4 == derived["grains"]["spheres_per_rod"]
        assert rec.atoms_per_grain == atoms == load_resolved(tmp_path / name / "scene.resolved.json").atoms_per_grain
        assert json.loads((tmp_path / name / "scene.resolved.json").read_text())["grains"]["spheres_per_rod"] == atoms
    assert load_resolved(tmp_path / "reference" / "scene.resolved.json").grains.representation == "exact"


def test_example_scenes_derive_what_their_decks_record(tmp_path):
    for name in ("ci-spheres", "ci-rods", "demo-rods"):
        scene = load_scene(ROOT / "campaigns" / "scenes" / f"{name}.yaml")
        rec = render_deck(scene, tmp_path / name).resolved
        derived = resolve(scene).to_json_dict()
        on_disk = json.loads((tmp_path / name / "scene.resolved.json").read_text())
        assert {k: on_disk[k] for k in derived} == derived  # LIGGGHTS multisphere: no engine override
        assert rec.deck["dt_s"] == resolve(scene).time.dt_s


def _broken(tmp_path: Path, edit) -> Path:
    _write("liggghts", _rods(), tmp_path / "d")
    path = tmp_path / "d" / "scene.resolved.json"
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))
    return path


@pytest.mark.bad_input
@pytest.mark.parametrize("edit, fragment", [
    (lambda d: d["grains"].pop("mass_kg"), "field 'grains.mass_kg' must be a number (missing"),
    (lambda d: d["contact"].update(kn_N_per_m="stiff"), "field 'contact.kn_N_per_m' must be a number (got \"stiff\""),
    (lambda d: d["grains"].update(count=True), "field 'grains.count' must be an integer (got true"),
    (lambda d: d.update(silo=[1]), "field 'silo' must be an object (got [1]"),
    (lambda d: d.pop("deck"), "field 'deck' must be an object (missing"),
    (lambda d: d.pop("scene"), "field 'scene' must be an object (missing"),
    (lambda d: d["scene"]["grains"].update(spheres_per_rod=2.5), "field 'scene.grains.spheres_per_rod' must be an "
                                                                  "integer (got 2.5"),
    (lambda d: d.update(gravity_m_per_s2=None), "field 'gravity_m_per_s2' must be a number (got null"),
], ids=["missing", "string", "bool", "section-list", "no-deck", "no-scene", "scene-spheres", "null"])
def test_a_bad_record_is_refused_naming_file_and_field(tmp_path, edit, fragment):
    path = _broken(tmp_path, edit)
    with pytest.raises(InputError) as err:
        load_resolved(path)
    assert err.value.exit_status == 2 and str(err.value).startswith(f"{path}: ") and fragment in str(err.value)


@pytest.mark.bad_input
@pytest.mark.parametrize("text, fragment", [(None, "no such file"),
                                            ("{", "not a readable JSON file, a resolved scene expected"),
                                            ("[1]", "not a resolved scene \\(expected a JSON object, found list")])
def test_an_absent_or_unreadable_record_is_refused(tmp_path, text, fragment):
    path = tmp_path / "scene.resolved.json"
    if text is not None:
        path.write_text(text)
    with pytest.raises(InputError, match=fragment) as err:
        load_resolved(path)
    assert err.value.exit_status == 2 and str(err.value).startswith(f"{path}: ")


# ---------------------------------------------------------------- what a report reads: RunMeta


def test_run_meta_of_a_record_an_engine_wrote(tmp_path):
    rec = _write("reference", _rods(), tmp_path / "ref")
    meta = load_run_meta(tmp_path / "ref" / "scene.resolved.json")
    assert meta == RunMeta(shape="rod", d_star_m=rec.grains.d_star_m, D_over_d_star=rec.silo.D_over_d_star,
                           aspect_ratio=2.0)
    assert meta.D_over_d_star == pytest.approx(5.0)


def test_run_meta_of_a_partial_record_and_of_none(tmp_path):
    """An imported run's record (silowf import: the silo and the grains' size from the dumps, null where it
    could not tell), and a run without one."""
    path = tmp_path / "scene.resolved.json"
    path.write_text(json.dumps({"source": "import", "engine": "unknown",
                                "silo": {"diameter_m": 0.03, "orifice_diameter_m": 0.012, "D_over_d_star": None},
                                "grains": {"shape": "sphere", "diameter_m": 0.0024, "d_star_m": 0.0024,
                                           "aspect_ratio": None, "count": 100}}))
    assert load_run_meta(path) == RunMeta(shape="sphere", d_star_m=0.0024, D_over_d_star=None, aspect_ratio=1.0)
    assert load_run_meta(tmp_path / "absent.json") == RunMeta(None, None, None, None)


@pytest.mark.bad_input
@pytest.mark.parametrize("text, fragment", [
    ('{"grains": {"shape": 3}}', "grains.shape = 3, expected a string"),
    ('{"silo": {"D_over_d_star": true}}', "silo.D_over_d_star = true, expected a number"),
    ('{"grains": [1]}', "'grains' must be an object, found [1]"),
    ("[1]", "not a resolved scene (expected a JSON object, found list)"),
    ("{", "not a readable JSON file, a resolved scene expected"),
])
def test_run_meta_refuses_a_value_of_the_wrong_type(tmp_path, text, fragment):
    path = tmp_path / "scene.resolved.json"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        load_run_meta(path)
    assert err.value.exit_status == 2 and str(err.value).startswith(f"{path}: ") and fragment in str(err.value)
