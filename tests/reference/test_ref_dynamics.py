"""Integrator, conservation laws, collisions, stability, determinism, discharge."""


import numpy as np
import pytest
from refhelp import D, RHO

from silowf.reference import (
    ContactModel,
    ReferenceEngine,
    SiloGeometry,
    params_from_paper,
    layered_fill,
    random_fill,
    set_threads,
    spherocylinder_mass_inertia,
    stability_limit,
)
from silowf.reference.driver import run_silo

r = D / 2
EX, EY, EZ = np.eye(3)


def test_free_rotation_slender_rod():
    """L/d = 10 tumbling in free space: |L|, L, KE conserved to 1e-6 over 1e5 steps; |q| = 1."""
    p = params_from_paper(D, 10 * D, RHO).replace(g=0.0)
    rng = np.random.default_rng(0)
    a = rng.normal(size=3)
    a /= np.linalg.norm(a)
    w = rng.normal(size=3) * 300.0  # rad/s, tumbling + spin
    eng = ReferenceEngine(p, [[0, 0, 0]], [a], angular_velocities=[w])
    L0 = eng.angular_momenta[0].copy()
    E0 = eng.energy()["kinetic_rotational"]
    for _ in range(10):
        eng.step(10_000)
        L = eng.angular_momenta[0]
        assert np.linalg.norm(L - L0) <= 1e-6 * np.linalg.norm(L0)
        assert abs(eng.energy()["kinetic_rotational"] - E0) <= 1e-6 * E0
        assert abs(np.linalg.norm(eng.quaternions[0]) - 1) < 1e-12
    assert eng.steps_done == 100_000
    # it really tumbled: the axis moved a lot
    assert np.linalg.norm(eng.axes[0] - a) > 0.1


def conservative(p):
    return p.replace(gamman_gg=0.0, gamman_gw=0.0, gammat_gg=0.0, gammat_gw=0.0, mu_gg=0.0, mu_gw=0.0)


def test_energy_conservation_closed_box():
    """e_n = 1, mu = 0: total energy drift < 1e-4 over 1e5 steps at the default dt (t_c/100)."""
    L = 3 * D
    p = conservative(params_from_paper(D, L, RHO))
    R = 5 * D
    X, A = random_fill(30, D, L, R, seed=3, packing=0.2)
    rng = np.random.default_rng(1)
    eng = ReferenceEngine(p, X, A, rng.normal(size=X.shape) * 0.05, rng.normal(size=X.shape) * 20,
                          geometry=SiloGeometry(R_silo=R, R_orifice=0.0))
    E0 = eng.energy()["total"]
    n_coll = 0
    for _ in range(100):
        eng.step(1000)
        n_coll += eng.n_contacts
        assert abs(eng.energy()["total"] - E0) < 1e-4 * E0
    assert n_coll > 0


def test_energy_never_increases_with_damping_and_friction():
    """Contact model 2 (the spring capped): passive to round-off. Model 3: test_ref_tangential.py."""
    L = 3 * D
    p = params_from_paper(D, L, RHO, mu=0.5, mu_wall=0.5).replace(contact_model=ContactModel.SPRING_CAP)
    R = 4 * D
    X, A = random_fill(20, D, L, R, seed=1, packing=0.2)
    rng = np.random.default_rng(2)
    eng = ReferenceEngine(p, X, A, rng.normal(size=X.shape) * 0.05, rng.normal(size=X.shape) * 20,
                          geometry=SiloGeometry(R_silo=R, R_orifice=0.0))
    E0 = prev = eng.energy()["total"]
    worst = -np.inf
    for _ in range(20_000):
        eng.step(1)
        E = eng.energy()["total"]
        worst = max(worst, E - prev)
        prev = E
    assert worst <= 1e-12 * E0  # round-off only
    assert prev < E0 - 1e-3 * E0  # and it did dissipate


def collide(p, x, a, v, geometry=None, steps_max=20000):
    eng = ReferenceEngine(p, x, a, v, geometry=geometry)
    t_contact, started = 0, False
    for _ in range(steps_max):
        eng.step(1)
        if eng.n_contacts > 0:
            started = True
            t_contact += 1
        elif started:
            break
    return eng, t_contact * p.dt


@pytest.mark.parametrize("L_over_d", [1.0, 3.0])
def test_head_on_grain_grain(L_over_d):
    p = params_from_paper(D, L_over_d * D, RHO).replace(g=0.0)
    v0 = 0.1
    gap = 1e-3 * D
    # side by side, parallel axes (x), approaching along y: centre-to-centre, no torque
    eng, tc = collide(p, [[0, 0, 0], [0, D + gap, 0]], [EX, EX], [[0, v0, 0], [0, -v0, 0]])
    v = eng.velocities
    e = (v[1, 1] - v[0, 1]) / (2 * v0)
    assert e == pytest.approx(0.9, rel=1e-2)
    assert tc == pytest.approx(p.t_c, rel=2e-2)
    assert np.abs(eng.angular_velocities).max() < 1e-9


@pytest.mark.parametrize("L_over_d", [1.0, 3.0])
def test_head_on_grain_wall(L_over_d):
    p = params_from_paper(D, L_over_d * D, RHO).replace(g=0.0)
    v0 = 0.1
    # falling tip-first onto the closed base: one vertex contact through the centre
    z = 0.5 * L_over_d * D + 1e-3 * D
    eng, tc = collide(p, [[0, 0, z]], [EZ], [[0, 0, -v0]], geometry=SiloGeometry(cylinder=False))
    e = eng.velocities[0, 2] / v0
    assert e == pytest.approx(0.9, rel=1e-2)
    assert tc == pytest.approx(p.t_c_wall, rel=2e-2)


def test_dt_above_stability_limit_refused():
    p = params_from_paper(D, 6 * D, RHO)
    lim = stability_limit(p)
    with pytest.raises(ValueError, match="stability limit"):
        ReferenceEngine(p.replace(dt=1.2 * lim), [[0, 0, 0]], [EX])
    # just below the limit it runs and stays finite (a rod tapping another at its tip)
    eng = ReferenceEngine(p.replace(dt=0.9 * lim, g=0.0), [[0, 0, 0], [0.5 * (6 * D - D), 0, D * 0.999]],
                          [EX, EY], [[0, 0, 0], [0, 0, -0.1]])
    eng.step(2000)
    assert np.all(np.isfinite(eng.positions)) and np.all(np.isfinite(eng.velocities))


@pytest.mark.slow
def test_deterministic_across_thread_counts():
    L = 3 * D
    p = params_from_paper(D, L, RHO)
    R = 8 * D
    X, A = layered_fill(600, D, L, R, seed=5)
    X[:, 2] += 2 * D  # falling onto the open orifice: rebuilds, removals, rim contacts
    out = []
    for th in (1, 2):
        set_threads(th)
        eng = ReferenceEngine(p, X, A, geometry=SiloGeometry(R_silo=R, R_orifice=2.5 * D))
        eng.step(1500)
        out.append((eng.positions, eng.quaternions, eng.velocities))
    set_threads(1)
    for a, b in zip(*out):
        assert np.array_equal(a, b)


@pytest.mark.slow
def test_discharge_counts_and_basal_force():
    L = 2 * D
    p = params_from_paper(D, L, RHO, k=2e4, dt_fraction=1 / 50)  # softer: fewer steps
    R, Ro = 5 * D, 2.2 * D
    X, A = random_fill(80, D, L, R, seed=2, packing=0.25)
    geo = SiloGeometry(R_silo=R, R_orifice=Ro)
    eng = ReferenceEngine(p, X, A, geometry=geo)
    W = 80 * p.mass * p.g
    eng.step(int(0.2 / p.dt))
    assert eng.n_removed == 0
    assert eng.kinetic_energy() < 1e-3 * W * D  # settled
    comp = eng.basal_force_components()
    assert comp["plug"] > 0 and comp["plate"] > 0
    assert 0.3 * W < eng.basal_force() < 1.05 * W  # wall friction carries the rest
    eng.remove_plug()
    eng.step(int(0.3 / p.dt))
    assert eng.n_removed > 10
    assert eng.n + eng.n_removed == 80
    assert eng.discharged_mass == pytest.approx(eng.n_removed * p.mass, rel=1e-12)
    assert set(eng.ids.tolist()).isdisjoint(set(range(80)) - set(eng.ids.tolist()))
    assert np.all(eng.positions[:, 2] > -2 * L)


@pytest.mark.slow
def test_driver_phases():
    L = 2 * D
    p = params_from_paper(D, L, RHO, k=2e4, dt_fraction=1 / 50)
    geo = SiloGeometry(R_silo=5 * D, R_orifice=2.5 * D)
    frames = []
    res = run_silo(p, geo, 40, seed=1, settle_ke_threshold=1e-3, max_time=0.5, output_every=0.02,
                   callback=frames.append, max_settle_time=0.25)
    phases = [f["phase"] for f in frames]
    assert phases[0] == "fill" and "settle" in phases and phases[-1] == "discharge"
    assert phases.index("discharge") > phases.index("settle")
    assert res["n_discharged"] == frames[-1]["n_discharged"] > 0
    for f in frames:
        assert f["positions"].shape == (f["n_grains"], 3) and np.all(np.isfinite(f["positions"]))


def test_driver_max_discharge_time_counts_from_the_opening():
    """As in the decks, time.max_discharge_time limits the discharge after the plug is removed, however
    early the bed settled (it is not a share of the total simulated time)."""
    p = params_from_paper(D, 2 * D, RHO, k=2e4, dt_fraction=1 / 50)
    geo = SiloGeometry(R_silo=5 * D, R_orifice=2.5 * D)
    res = run_silo(p, geo, 40, seed=1, settle_ke_threshold=1e-3, max_time=2.0, output_every=0.01,
                   max_settle_time=1.0, max_discharge_time=0.05)
    assert res["reason"] == "max_time" and res["t_open"] < 1.0
    assert res["t_end"] - res["t_open"] == pytest.approx(0.05, abs=0.011)


def _pair_forces(eng):
    """Grain-grain contact forces keyed by the unordered id pair, as the force on the smaller id."""
    c = eng.contacts()
    out = {}
    for i, j, f in zip(c["i"], c["j"], c["force"]):
        if j >= 0:
            out[(min(i, j), max(i, j))] = f if i < j else -f
    return out


@pytest.mark.slow
def test_tangential_springs_survive_list_rebuilds_and_renumbering():
    """A settled frictional pile stays put while a far-away falling grain forces a neighbour-list rebuild
    (with spatial renumbering of all grains) every few steps: every contact force, tangential part included,
    is unchanged to within the pile's creep — a lost or sign-flipped spring would change it by O(μ F_n).
    Contact model 2, whose pile comes to rest: under model 3 this pile keeps creeping (forces change by
    2–5 % per 300 steps, with or without the faller; docs/reference.md). The transfer is the same for both
    (model 3: the Galilean-invariance test below)."""
    p = params_from_paper(D, 3 * D, RHO, k=2e4, mu=0.5, dt_fraction=0.05).replace(
        contact_model=ContactModel.SPRING_CAP)
    R = 6 * D
    X, A = layered_fill(60, D, 3 * D, R, seed=3)
    X = np.vstack([X, [0.0, 0.0, 10.0]])  # the faller: 10 m above the pile (reaches it after 1.4 s)
    A = np.vstack([A, [1.0, 0.0, 0.0]])
    eng = ReferenceEngine(p, X, A, geometry=SiloGeometry(R_silo=R, plug=True))
    eng.step(int(1.2 / p.dt))
    before = _pair_forces(eng)
    ft = [np.linalg.norm(f - np.dot(f, n) * n) for f, n in zip(eng.contacts()["force"], eng.contacts()["normal"])]
    assert len(before) > 40 and max(ft) > 0.05 * max(np.linalg.norm(f) for f in before.values())
    rebuilds = eng._e.n_rebuilds
    eng.step(300)
    assert eng._e.n_rebuilds - rebuilds >= 100
    after = _pair_forces(eng)
    assert before.keys() == after.keys()
    fmax = max(np.linalg.norm(f) for f in before.values())
    # the pile's own creep over these 300 steps is ~0.2 % of the largest force (measured without the faller)
    assert max(np.linalg.norm(after[k] - before[k]) for k in before) < 1e-2 * fmax


def test_oblique_frictional_collision_is_galilean_invariant_through_rebuilds():
    """Two spheres collide obliquely (μ = 0.5: stick then slip) at rest and while both drift at 200 m/s:
    the drift rebuilds the neighbour list every step and renumbers the pair (the leading grain enters the
    next cell first, so the pair's owner changes), yet the outcome — relative velocity and spins — must be
    the same to round-off. A lost or sign-flipped tangential spring changes the spins by ≈ 4 %."""
    p = params_from_paper(D, D, RHO, k=2e4, mu=0.5, dt_fraction=0.05).replace(g=0.0)

    def collide(U):
        X = [[0.999 * D, 0, 0], [0, 0, 0], [-0.5, 0, 0]]  # A (leading in +x), B, a far grain that anchors the cells
        V = [[U - 0.05, 0.4, 0.0], [U, 0, 0], [0, 0, 0]]
        eng = ReferenceEngine(p, X, [EX] * 3, V, geometry=SiloGeometry.free_space())
        r0 = eng._e.n_rebuilds
        for _ in range(60):  # ≈ 3 contact times
            eng.step(1)
        v, w = eng.velocities, eng.angular_velocities
        return v[0] - v[1], w[:2], eng._e.n_rebuilds - r0

    dv0, w0, n0 = collide(0.0)
    dv1, w1, n1 = collide(200.0)
    assert n0 <= 1 and n1 >= 50
    assert np.linalg.norm(w0) > 10.0  # friction acted
    assert np.abs(dv1 - dv0).max() <= 1e-9 * np.abs(dv0).max()
    assert np.abs(w1 - w0).max() <= 1e-9 * np.abs(w0).max()


def _inner_wall_contact(eng, Ro):
    """(tangential force, contact radius) of the grain's wall contact nearest the orifice edge."""
    c = eng.contacts()
    walls = [k for k in range(len(c["i"])) if c["j"][k] < 0]
    k = min(walls, key=lambda k: abs(np.hypot(*c["contact_point"][k][:2]) - Ro))
    f, n = c["force"][k], c["normal"][k]
    return f - np.dot(f, n) * n, np.hypot(*c["contact_point"][k][:2])


@pytest.mark.parametrize("L_over_d", [1.0, 3.0])
@pytest.mark.parametrize("direction", [-1, +1])
def test_sticking_contact_keeps_its_spring_across_the_orifice_edge(L_over_d, direction):
    """A grain resting on the plate is moved radially at a prescribed 10 µm/s, slowly enough to stick (the
    spring stays below μF_n/k_t), across the orifice edge — inwards (its plate contact becomes the rim
    contact) and outwards (back onto the plate). The tangential spring lives while the contact lives, so
    the friction force is continuous across the edge; a spring reset at the edge drops it to ≈ 0.
    Prescribed motion: before each step the velocity and angular momentum are set so that, after the
    integrator's first half kick, v = (±10 µm/s, 0, 0) and ω = 0 exactly."""
    p = params_from_paper(D, L_over_d * D, RHO, k=2e4, mu=0.3, dt_fraction=0.05)
    Ro = 3 * D
    geo = SiloGeometry(cylinder=False, R_orifice=Ro, plug=False, removal=False)
    m, i_par, i_perp = spherocylinder_mass_inertia(p.d, p.L, p.density)
    inv_inertia = np.array([1 / i_par, 1 / i_perp, 1 / i_perp])  # body axis along x
    n_contacts = 1 if L_over_d == 1 else 2
    delta0 = m * p.g / (n_contacts * p.kn)  # resting overlap per contact
    range_ = p.mu_gw * p.kn * delta0 / p.kt  # spring length at the Coulomb limit (m)
    v = 1e-5
    half = 0.5 * (p.L - p.d)
    # the inner end (rod lying radially along x) starts half a spring range from the edge
    x0 = Ro + half - direction * 0.5 * range_
    eng = ReferenceEngine(p, [[x0, 0.0, r - delta0]], [EX], geometry=geo)
    V = np.array([direction * v, 0.0, 0.0])
    history = []
    for _ in range(int(range_ / (v * p.dt))):
        eng.set_velocities([V - 0.5 * p.dt * eng.forces[0] / m])
        eng.set_angular_velocities([-0.5 * p.dt * inv_inertia * eng.torques[0]])
        eng.step(1)
        ft, rho = _inner_wall_contact(eng, Ro)
        history.append((eng.positions[0, 0] - half, np.linalg.norm(ft)))
    xs, fts = np.array(history).T
    crossed = np.flatnonzero(np.diff(np.sign(xs - Ro)))
    assert len(crossed) == 1  # the inner end crossed the edge exactly once
    k = crossed[0]
    mu_fn = p.mu_gw * p.kn * delta0
    assert 0.3 * mu_fn < fts[k] < mu_fn  # sticking, spring half loaded at the edge
    assert fts[k + 1] == pytest.approx(fts[k], rel=0.02)
    assert np.all(np.diff(fts[k - 20 : k + 20]) > 0)  # still loading steadily on both sides


def test_rod_across_the_orifice_rests_on_the_rim_and_carries_its_weight():
    """A rod a little shorter than the hole (L/d = 6, caps 0.05 d inside the rim, μ = 0.3) released flat
    across it rests on the rim with both caps: after 0.1 s it has not moved, and the basal force equals its
    weight, shared by two rim contacts. (A single rim contact per rod — the segment's closest point to the
    rim — holds one cap at a time.)"""
    p = params_from_paper(D, 6 * D, RHO, k=2e4, mu=0.3, dt_fraction=0.05)
    hl, eps = 0.5 * (p.L - D), 0.05 * D
    geo = SiloGeometry(cylinder=False, R_orifice=hl + eps, plug=False)
    m = spherocylinder_mass_inertia(p.d, p.L, p.density)[0]
    dl = m * p.g / (2 * p.kn)  # static overlap of each cap (normals nearly vertical)
    z = np.sqrt((r - dl) ** 2 - eps**2)
    eng = ReferenceEngine(p, [[0.0, 0.0, z]], [[np.cos(0.4), np.sin(0.4), 0.0]], geometry=geo)
    eng.step(int(0.1 / p.dt))
    assert eng.n == 1 and eng.n_removed == 0
    assert np.linalg.norm(eng.positions[0] - [0.0, 0.0, z]) < 1e-3 * D
    assert abs(eng.axes[0, 2]) < 1e-3
    assert eng.basal_force() == pytest.approx(m * p.g, rel=1e-3)
    assert len(eng.contacts()["i"]) == 2
