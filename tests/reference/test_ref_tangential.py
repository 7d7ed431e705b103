"""The Coulomb cap of the tangential force: contact model 3 (the paper's law, default) and 2 (LIGGGHTS').

Model 3 caps the whole tangential force, |Ft| = min(|-kt dt - m_eff gamma_t v_t|, mu |Fn|) along the trial
force, and on a slip sets the spring to dt = -(Ft + m_eff gamma_t v_t) / kt. Model 2 caps the spring only
(|kt dt| <= mu |Fn|) and adds the damping only while sticking.
"""

import hashlib

import numpy as np
import pytest
from refhelp import D, RHO

from silowf.errors import InputError
from silowf.reference import (
    MODEL_REVISION,
    ContactModel,
    ReferenceEngine,
    SiloGeometry,
    layered_fill,
    params_from_paper,
    random_fill,
    spherocylinder_mass_inertia,
)

r = D / 2
EX, EY, EZ = np.eye(3)
SPRING, TOTAL = ContactModel.SPRING_CAP, ContactModel.TOTAL_CAP


def oracle(model, n_steps, v, dt, kt, damping, fmax):
    """(tangential force along the drag, spring) after each of n_steps steps of a contact dragged at a constant
    tangential speed v (m/s) under a constant normal force: the two laws in one dimension, written out."""
    h, out = 0.0, []
    for _ in range(n_steps):
        h += v * dt
        spring = -kt * h
        capped = spring - damping * v if model == TOTAL else spring
        if abs(capped) > fmax:
            f = fmax * np.sign(capped)
            h = -(f + damping * v) / kt if model == TOTAL else h * fmax / abs(capped)
        else:
            f = spring - damping * v
        out.append((f, h))
    return np.array(out)


def prescribe(eng, V, inv_inertia):
    """Set velocity and angular momentum so that, after the integrator's first half kick (the state the
    forces are computed from), every grain moves at V (n,3) without spinning."""
    m = eng.masses[:, None]
    eng.set_velocities(V - 0.5 * eng.dt * eng.forces / m)
    eng.set_angular_velocities(-0.5 * eng.dt * inv_inertia * eng.torques)


def drag(model, wall, v, n_steps):
    """A contact dragged along x at speed v under the normal force kn delta0 = m g (g = 0 in the integrator,
    the overlap is held): a rod lying along x on the plate (grain-wall: its two end contacts), or a rod along y
    lying across a rod along x at rest (grain-grain: one contact). Returns (per step and contact: Ft along x,
    Ft along y of the rod, Fn, |spring| from the elastic energy), params, Fn per contact, m_eff gamma_t)."""
    p = params_from_paper(D, 3 * D, RHO, mu=0.3, mu_wall=0.3).replace(g=0.0, contact_model=model)
    m, i_par, i_perp = spherocylinder_mass_inertia(p.d, p.L, p.density)
    delta0 = m * 9.8 / p.kn
    if wall:
        eng = ReferenceEngine(p, [[0.0, 0.0, r - delta0]], [EX], geometry=SiloGeometry(cylinder=False))
        inv_inertia = np.array([[1 / i_par, 1 / i_perp, 1 / i_perp]])
        V = np.array([[v, 0.0, 0.0]])
        damping, n_contacts = m * p.gammat_gw, 2
    else:
        eng = ReferenceEngine(p, [[0.0, 0.0, 0.0], [0.0, 0.0, D - delta0]], [EX, EY])
        inv_inertia = np.array([[1 / i_par, 1 / i_perp, 1 / i_perp], [1 / i_perp, 1 / i_par, 1 / i_perp]])
        V = np.array([[0.0, 0.0, 0.0], [v, 0.0, 0.0]])
        damping, n_contacts = 0.5 * m * p.gammat_gg, 1
    rows = []
    for _ in range(n_steps):
        prescribe(eng, V, inv_inertia)
        eng.step(1)
        F = eng.forces[-1]  # on the dragged rod; its contacts share the load equally
        c = eng.contacts()
        assert len(c["i"]) == n_contacts
        elastic = eng.energy()["elastic"] - n_contacts * 0.5 * p.kn * delta0**2
        rows.append((F[0] / n_contacts, F[1], F[2] / n_contacts, np.sqrt(max(0.0, 2 * elastic / (n_contacts * p.kt)))))
    return np.array(rows), p, p.kn * delta0, damping


@pytest.mark.parametrize("wall", [True, False], ids=["grain-wall", "grain-grain"])
@pytest.mark.parametrize("model", [TOTAL, SPRING], ids=["model3", "model2"])
def test_dragged_contact_follows_its_law(model, wall):
    """Dragged at 0.1 mm/s the contact first sticks (Ft = -kt dt - m_eff gamma_t v_t, dt = v t), then slides.
    Model 3: |Ft| = mu |Fn| exactly from the step at which |-kt dt - m_eff gamma_t v| reaches it (about 11 steps
    before the spring alone does), with the spring at |mu Fn - m_eff gamma_t v| / kt. Model 2: the spring alone
    reaches the cap; until then the damping pushes |Ft| above mu |Fn|. Each against the 1-d law (`oracle`)."""
    v, n = 1e-4, 300
    got, p, Fn, damping = drag(model, wall, v, n)
    assert np.allclose(got[:, 2], Fn, rtol=1e-9, atol=0)  # the normal force is held: kn delta0, no damping
    assert np.abs(got[:, 1]).max() < 1e-12 * Fn
    want = oracle(model, n, v, p.dt, p.kt, damping, p.mu_gw * Fn)
    np.testing.assert_allclose(got[:, 0], want[:, 0], rtol=1e-9, atol=1e-12 * Fn)
    np.testing.assert_allclose(got[:, 3], np.abs(want[:, 1]), rtol=1e-5, atol=1e-9 * abs(want[:, 1]).max())
    fmax = p.mu_gw * Fn
    spring = p.kt * v * p.dt * np.arange(1, n + 1)
    stick = spring + damping * v <= fmax if model == TOTAL else spring <= fmax
    assert 100 < stick.sum() < n - 100  # both regimes are covered
    # sticking: Ft = -kt dt - m_eff gamma_t v_t with dt = v t
    np.testing.assert_allclose(got[stick, 0], -(spring[stick] + damping * v), rtol=1e-9)
    slide = ~stick
    if model == TOTAL:
        # |Ft| = mu |Fn| to round-off, Fn being the engine's own normal force
        np.testing.assert_allclose(np.abs(got[slide, 0]), p.mu_gw * got[slide, 2], rtol=1e-14)
        assert np.all(np.abs(got[:, 0]) <= p.mu_gw * got[:, 2] * (1 + 1e-14))
        np.testing.assert_allclose(got[slide, 3], abs(fmax - damping * v) / p.kt, rtol=1e-5)
    else:
        assert np.abs(got[:, 0]).max() > fmax + 0.5 * damping * v  # the damping adds to a spring near the cap
        np.testing.assert_allclose(got[slide, 0], -p.mu_gw * got[slide, 2], rtol=1e-14)
        np.testing.assert_allclose(got[slide, 3], fmax / p.kt, rtol=1e-5)


def fingerprint(model):
    """SHA-256 of the state after 4 000 steps of 150 rods (mu = 0.5, wall mu = 0.4) falling from a layered
    start, with random velocities and spins, into a silo with an open orifice: sliding and sticking
    grain-grain, plate, rim and cylinder contacts."""
    p = params_from_paper(D, 3 * D, RHO, k=2e4, mu=0.5, mu_wall=0.4, dt_fraction=0.05).replace(contact_model=model)
    R = 5 * D
    X, A = layered_fill(150, D, 3 * D, R, seed=7)
    rng = np.random.default_rng(11)
    eng = ReferenceEngine(p, X, A, rng.normal(size=X.shape) * 0.1, rng.normal(size=X.shape) * 20,
                          geometry=SiloGeometry(R_silo=R, R_orifice=2.2 * D, plug=False))
    eng.step(4000)
    h = hashlib.sha256()
    for a in (eng.ids, eng.positions, eng.velocities, eng.quaternions, eng.angular_momenta):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


#: `fingerprint(2)` of the engine before contact model 3 existed (commit c6c14da, GCC -O3, x86-64, no
#: -march=native): model 2 must reproduce the runs made before it bitwise
MODEL_2_FINGERPRINT = "2b931cd53ab5d079d34249d30db00e24f744376781e3189c818d981dcd228195"


def test_model_2_reproduces_the_old_trajectories_bitwise():
    assert fingerprint(SPRING) == MODEL_2_FINGERPRINT
    assert fingerprint(TOTAL) != MODEL_2_FINGERPRINT  # the test sees the difference


def slide_rod(model, v0, e_n=0.9):
    """A rod (L/d = 3) lying on the plate (two end contacts at their static overlap) launched along its axis
    at v0: (times, velocities along x, positions along x) until it stops."""
    p = params_from_paper(D, 3 * D, RHO, e_n=e_n, mu=0.3, mu_wall=0.3).replace(contact_model=model)
    delta0 = p.mass * p.g / (2 * p.kn)
    eng = ReferenceEngine(p, [[0.0, 0.0, r - delta0]], [EX], [[v0, 0.0, 0.0]], geometry=SiloGeometry(cylinder=False))
    n_stop = v0 / (p.mu_gw * p.g) / p.dt  # steps to the analytic stop
    every = max(1, int(n_stop / 2000))
    t, vx, x = [0.0], [v0], [0.0]
    while vx[-1] > 0.0 and len(t) * every < 2 * n_stop:
        eng.step(every)
        t.append(eng.time)
        vx.append(eng.velocities[0, 0])
        x.append(eng.positions[0, 0])
    return np.array(t), np.array(vx), np.array(x), p


@pytest.mark.parametrize("v0", [0.2, 1e-3])
def test_sliding_rod_decelerates_at_mu_g(v0):
    """Model 3: a rod sliding on the plate decelerates at mu g (fit over 0.9 v0 > v > 0.1 v0) and stops after
    v0^2 / (2 mu g), both within 1 % (measured: 1e-11 and 3e-7): its kinetic energy goes into the Coulomb
    friction work mu m g s. At 1 mm/s model 2 stops 2.9 % short: for its first steps the spring is below the
    cap and the damping m gamma_t v (1.3 mu Fn per contact) brakes the rod on top of friction."""
    t, vx, x, p = slide_rod(TOTAL, v0)
    a = p.mu_gw * p.g
    mid = (vx < 0.9 * v0) & (vx > 0.1 * v0)
    assert mid.sum() > 100
    slope = np.polyfit(t[mid], vx[mid], 1)[0]
    assert -slope == pytest.approx(a, rel=1e-2)
    assert x[-1] == pytest.approx(v0**2 / (2 * a), rel=1e-2)
    if v0 < 0.01:
        _, _, x2, _ = slide_rod(SPRING, v0)
        assert x2[-1] < 0.98 * v0**2 / (2 * a)


def test_total_cap_energy_rises_are_small():
    """Model 2 never raises the total energy (`test_energy_never_increases_with_damping_and_friction`). Model
    3's slip rule stores the damping part in the spring (|kt dt| = |mu Fn - m_eff gamma_t v_t| while the damping
    exceeds the cap), so the bookkeeping energy 1/2 kt |dt|^2 can rise on a slip: in this box of 20 tumbling
    rods (mu = 0.5) the rises add up to < 1 % (measured 0.37 %) of the energy dissipated over 2e4 steps."""
    L = 3 * D
    p = params_from_paper(D, L, RHO, mu=0.5, mu_wall=0.5)
    assert p.contact_model == TOTAL == MODEL_REVISION
    R = 4 * D
    X, A = random_fill(20, D, L, R, seed=1, packing=0.2)
    rng = np.random.default_rng(2)
    eng = ReferenceEngine(p, X, A, rng.normal(size=X.shape) * 0.05, rng.normal(size=X.shape) * 20,
                          geometry=SiloGeometry(R_silo=R, R_orifice=0.0))
    E0 = prev = eng.energy()["total"]
    rises = 0.0
    for _ in range(20_000):
        eng.step(1)
        E = eng.energy()["total"]
        rises += max(0.0, E - prev)
        prev = E
    assert prev < E0 - 1e-3 * E0
    assert 0.0 < rises < 1e-2 * (E0 - prev)


def test_contact_model_is_typed():
    p = params_from_paper(D, 3 * D, RHO)
    assert p.contact_model is MODEL_REVISION and int(MODEL_REVISION) == 3 and str(MODEL_REVISION) == "3"
    assert ContactModel(2) is SPRING
    ReferenceEngine(p.replace(contact_model=2), [[0, 0, 0]], [EX])  # the number is accepted
    with pytest.raises(ValueError):
        ReferenceEngine(p.replace(contact_model=1), [[0, 0, 0]], [EX])


def test_runs_choose_and_record_the_contact_model():
    """`engine: reference` runs use MODEL_REVISION unless the scene's contact.model_revision says otherwise; the
    revision goes into engine_version and scene.resolved.json, from which the child process builds its params;
    a scene that chooses none keeps its identity, other engines refuse the key."""
    from silowf.engines.reference import ReferenceAdapter
    from silowf.engines.reference.child import params_from_resolved
    from silowf.scene import scene_from_dict, scene_hash

    data = {"engine": "reference", "grains": {"shape": "rod", "aspect_ratio": 3, "count": 50},
            "silo": {"diameter": "10 d*", "orifice_diameter": "5 d*"}}
    adapter = ReferenceAdapter()
    plain = scene_from_dict(data)
    for chosen, model in ((None, MODEL_REVISION), (2, SPRING), (3, TOTAL)):
        scene = scene_from_dict({**data, "contact": {} if chosen is None else {"model_revision": chosen}})
        assert adapter.version(scene).endswith(f"(contact model {int(model)})")
        res = adapter._resolved(scene, 1)
        assert res.deck["contact_model"] == int(model)
        assert params_from_resolved(res)[0].contact_model is model
        assert (scene_hash(scene) == scene_hash(plain)) == (chosen is None)
    with pytest.raises(InputError, match="contact.model_revision.*SPRING_CAP"):
        adapter.check(scene_from_dict({**data, "contact": {"model_revision": 1}}), 1)
    with pytest.raises(InputError, match="contact.model_revision: only for engine 'reference'"):
        scene_from_dict({**data, "engine": "liggghts", "grains": {"shape": "sphere", "count": 50},
                         "contact": {"model_revision": 2}})
