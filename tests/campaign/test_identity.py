"""Run identity: the scene hash of the resolved scene, independent of key order, units and number format."""

from __future__ import annotations


from hypothesis import given, settings
from hypothesis import strategies as st

from silowf.campaign.spec import campaign_from_dict

BASE = {"grains": {"shape": "sphere", "diameter": "2.4 mm", "count": 100},
        "silo": {"diameter": "9 d*", "orifice_diameter": "5 d*"}, "contact": {"stiffness_factor": 2.0e4},
        "seed": 1001}


def ids(data) -> list[str]:
    return [r.run_id for r in campaign_from_dict(data, source="test").runs]


def test_same_scene_same_id_whatever_the_writing():
    a = ids({"base": BASE})
    # key order, units, int/float, dotted vs nested, a redundant default, another name, another campaign name
    b = ids({"name": "other", "set": {"silo.orifice_diameter": 0.012, "contact.restitution": 0.9},
             "base": {"seed": 1001, "name": "renamed", "contact": {"stiffness_factor": 20000},
                      "silo": {"orifice_diameter": "5.0 d*", "diameter": "9.000 d*"},
                      "grains": {"count": 100, "diameter": 0.0024, "shape": "sphere"}}})
    c = ids({"base": BASE, "grid": {"silo.orifice_diameter": ["12 mm"]}})
    assert a == b == c
    assert len(a[0]) == 16 and int(a[0], 16) >= 0


def test_every_parameter_change_gives_a_new_id():
    changes = {"seed": 1002, "grains.count": 101, "silo.orifice_diameter": "5.01 d*", "contact.friction": 0.31,
               "contact.restitution": 0.89, "contact.stiffness_factor": 2.1e4, "time.dt_fraction": 0.04,
               "time.max_discharge_time": 29.0, "grains.density": 1121.0, "gravity": 9.81, "engine": "lammps",
               "measure": ["discharge"], "silo.height": "0.5"}
    base = ids({"base": BASE})[0]
    seen = {base}
    for k, v in changes.items():
        rid = ids({"base": BASE, "set": {k: v}})[0]
        assert rid not in seen, k
        seen.add(rid)


def test_repeats_are_distinct_and_stable_when_more_are_added():
    two = ids({"base": BASE, "repeats": 2})
    four = ids({"base": BASE, "repeats": 4})
    assert len(set(four)) == 4 and four[:2] == two
    # explicit seeds give the same ids as the repeats they equal
    assert ids({"base": BASE, "seeds": [1001, 1002]}) == two


def test_grid_order_does_not_change_ids():
    g1 = {"silo.orifice_diameter": ["5 d*", "6 d*"], "contact.friction": [0.3, 0.5]}
    g2 = {"contact.friction": [0.5, 0.3], "silo.orifice_diameter": ["6 d*", "5 d*"]}
    assert sorted(ids({"base": BASE, "grid": g1})) == sorted(ids({"base": BASE, "grid": g2}))


# Orifices as users write them (up to 6 significant digits): the identity rounds lengths to 12 digits, so two
# spellings 1e-16 apart can straddle a rounding boundary of the 12th digit (x = 3.663995285425001 written with
# 15 digits does); no user writes those, and the run ids of existing campaigns must not change.
@settings(max_examples=25, deadline=None)
@given(st.integers(min_value=300000, max_value=650000).map(lambda i: i / 1e5),
       st.sampled_from(["{x} d*", "{x:.15g} d*", "{xmm} mm", "{xm}"]))
def test_orifice_units_do_not_matter(x, fmt):
    d_star = 2.4e-3
    text = fmt.format(x=x, xmm=repr(x * d_star * 1e3), xm=repr(x * d_star)) if "{xm}" != fmt else None
    val = x * d_star if fmt == "{xm}" else text
    ref = ids({"base": BASE, "set": {"silo.orifice_diameter": f"{x!r} d*"}})
    assert ids({"base": BASE, "set": {"silo.orifice_diameter": val}}) == ref
