"""Estimates: the planned simulated time and work (residual heap, Beverloo discharge, clog wait), the
throughput measured from a run's engine log and cached per host under $XDG_CACHE_HOME, and an ETA that stays
honest through the residual-heap trickle."""

from __future__ import annotations

import io
import json
import math

import pytest
import yaml

from silowf import cost, progress
from silowf.progress import RunProgress
from silowf.engines.silo_plan import resolved_record
from silowf.rundir import ENGINE_LOG, RESOLVED_NAME, SCENE_COPY, SUMMARY
from silowf.scene import canonical_scene, load_scene, resolve, scene_from_dict
from silowf.resources import examples_dir


@pytest.fixture(autouse=True)
def cache_home(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    return tmp_path / "cache"


def demo():
    return load_scene(examples_dir() / "scenes" / "demo-rods.yaml")


def with_orifice(scene, d_star):
    d = canonical_scene(scene)
    d["silo"]["orifice_diameter"] = f"{d_star} d*"
    return scene_from_dict(d)


def test_plan_residual_heap_beverloo_discharge_and_clog_wait():
    s = demo()
    r = resolve(s)
    p = cost.plan(s)
    g, silo = r.grains, r.silo
    R, Ro = silo.diameter_m / 2, silo.orifice_diameter_m / 2
    # cone of slope HEAP_SLOPE from the orifice edge to the wall, integrated by the midpoint rule
    n = 20000
    heap = sum(2 * math.pi * (Ro + (k + 0.5) * (R - Ro) / n) * cost.HEAP_SLOPE["rod"] * (k + 0.5) * (R - Ro) / n
               for k in range(n)) * (R - Ro) / n
    assert p.residual_grains == pytest.approx(heap * g.packing_fraction_estimate / g.volume_m3, abs=1)
    q = cost.beverloo_rate_kg_s(r) / g.mass_kg
    assert p.last_exit_s == pytest.approx(cost.DISCHARGE_STRETCH["rod"] * (g.count - p.residual_grains) / q)
    assert p.discharge_s == pytest.approx(p.last_exit_s + s.time.clog_time)
    assert p.settle_s == pytest.approx(math.sqrt(2 * g.insert_height_m / r.gravity_m_per_s2) + 0.1)
    assert p.steps == pytest.approx(p.simulated_s / r.time.dt_s)
    # every grain is in the box through the settle; fewer than all, more than the heap, during the discharge
    settle_work = g.count * p.settle_s / r.time.dt_s
    dis_steps = p.discharge_s / r.time.dt_s
    assert p.residual_grains * dis_steps < p.grain_steps - settle_work < g.count * dis_steps
    # a wider orifice (Beverloo: W ∝ (D − k d*)^{5/2}) empties sooner and leaves a smaller heap
    wide = cost.plan(with_orifice(s, 9))
    assert wide.last_exit_s < p.last_exit_s and wide.residual_grains < p.residual_grains


def test_plan_is_capped_by_max_discharge_time():
    d = canonical_scene(demo())
    d["time"]["max_discharge_time"] = 0.3
    p = cost.plan(scene_from_dict(d))
    assert p.discharge_s == 0.3


def fake_run(tmp_path, scene, cpu_s, rows):
    """A run directory as the runner leaves it: the scene, its resolved form, a summary and an engine log
    with thermo rows (step, time, atoms, ke, m_out)."""
    run = tmp_path / "run"
    run.mkdir()
    (run / SCENE_COPY).write_text(yaml.safe_dump(canonical_scene(scene)))
    (run / RESOLVED_NAME).write_text(json.dumps(resolved_record(scene, {}).to_json_dict()))
    (run / SUMMARY).write_text(json.dumps({"status": "finished", "engine": scene.engine, "ranks": 1,
                                           "cpu_time_s": cpu_s, "wall_time_s": cpu_s * 1.1}))
    lines = ["SILOWF_PHASE settle"] + [f"{st} {t} {a} 0.0 {m}" for st, t, a, m in rows]
    (run / ENGINE_LOG).write_text("\n".join(lines) + "\n")
    return run


def test_record_run_measures_cpu_per_grain_step_and_the_estimate_uses_it(tmp_path, cache_home):
    s = demo()  # 3 spheres per rod: atoms = 3 × grains
    rows = [(0, 0.0, 0, 0.0), (1, 1e-5, 4500, 0.0), (1001, 0.0123, 4500, 0.0), (2001, 0.0246, 3000, 0.01)]
    run = fake_run(tmp_path, s, 12.0, rows)
    steps, work = cost.measured_work(run, 3)
    assert steps == 2001
    assert work == 0 * 1 + 1500 * 1000 + 1500 * 1000  # grains in the box over each interval (left value)
    t = cost.record_run(run)
    ovh = cost.STEP_OVERHEAD_ATOMS["liggghts"] / 3
    expect = (12.0 - cost.STARTUP_S["liggghts"]) / (work + ovh * steps) * 1e6
    assert t.cpu_us_per_grain_step == pytest.approx(expect)
    stored = json.loads((cache_home / "silowf" / cost.CACHE_FILE).read_text())
    assert list(stored) == [cost.throughput_key(s, 1)] and stored[cost.throughput_key(s, 1)]["source"] == "run"
    e = cost.estimate(s, 1)
    p = cost.plan(s)
    assert e["calibrated"] == 1.0
    assert e["cpu_s"] == pytest.approx(expect * 1e-6 * (p.grain_steps + ovh * p.steps) + cost.STARTUP_S["liggghts"])
    # another representation or rank count is not calibrated by it
    assert cost.estimate(s, 2)["calibrated"] == 0.0
    spheres = load_scene(examples_dir() / "scenes" / "ci-spheres.yaml")
    assert cost.throughput_key(spheres, 1) != cost.throughput_key(s, 1)
    assert cost.estimate(spheres, 1)["calibrated"] == 0.0


def test_a_damaged_cache_is_ignored_and_the_estimate_says_it_is_uncalibrated(cache_home):
    (cache_home / "silowf").mkdir(parents=True)
    (cache_home / "silowf" / cost.CACHE_FILE).write_text("{not json")
    s = demo()
    assert cost.estimate(s, 1)["calibrated"] == 0.0
    buf = io.StringIO()
    cost.print_estimate(s, "liggghts", 1, stream=buf)
    assert "uncalibrated" in buf.getvalue() and "CPU-s per simulated s" in buf.getvalue()


def test_small_scenes_are_not_probed(cache_home):
    s = load_scene(examples_dir() / "scenes" / "ci-spheres.yaml")
    assert cost.estimate(s, 1)["wall_s"] < cost.PROBE_WORTH_S
    cost.calibrate(s, 1)
    assert not (cache_home / "silowf" / cost.CACHE_FILE).exists()


def test_probe_scene_keeps_the_grains_contact_and_time_step():
    s = demo()
    p = cost.probe_scene(s)
    rs, rp = resolve(s), resolve(p)
    assert rp.grains.count == cost.PROBE_GRAINS
    for k in ("shape", "spheres_per_rod", "aspect_ratio", "representation"):
        assert getattr(rp.grains, k) == getattr(rs.grains, k)
    assert rp.time.dt_s == pytest.approx(rs.time.dt_s) and p.engine == s.engine
    assert rp.silo.D_over_d_star == cost.PROBE_ORIFICE_D_STAR


# ------------------------------------------------------------------ ETA
def replay(plan, rows, wall_per_sim_s):
    """Feed thermo rows (time, grains, discharged kg) at a constant wall cost per simulated second and per
    grain (+ overhead), the discharge starting at ``plan.settle_s``; returns [(sim time, eta, true wall
    left, simulated s since the last exit)]."""
    p = RunProgress(atoms_per_grain=1, grain_mass_kg=1e-3, n_grains_total=rows[0][1], plan=plan)
    p.feed("SILOWF_PHASE settle")
    wall, t_prev, m_prev, t_exit = 0.0, 0.0, 0.0, 0.0
    out = []
    for k, (t, n, m) in enumerate(rows):
        wall += wall_per_sim_s * (t - t_prev) * (p.grains_in_silo + plan.step_overhead_grains)
        t_prev = t
        p.feed(f"{k} {t} {n} 0.0 {m}")
        if p.phase == "settle" and t >= plan.settle_s - 1e-12:
            p.feed("SILOWF_PHASE discharge")
        if m > m_prev:
            t_exit, m_prev = t, m
        p.sample(wall)
        out.append((t, p.eta_s(), wall, t - t_exit))
    return [(t, e, wall - w, since) for t, e, w, since in out]


def test_eta_is_honest_through_the_residual_heap_trickle():
    heap, n0 = 100, 400
    plan = cost.Plan(settle_s=0.2, last_exit_s=0.6, clog_time_s=0.5, max_discharge_s=10.0, residual_grains=heap,
                     steps=0, grain_steps=0, atoms_per_grain=1, step_overhead_grains=0.0)
    dt = 0.01
    rows, t = [], 0.0
    while t < 0.2 - 1e-9:  # settle
        t += dt
        rows.append((t, n0, 0.0))
    t_open = t
    n = n0
    while n > heap + 20:  # bulk flow, as planned
        t += dt
        n -= 5
        rows.append((t, n, (n0 - n) * 1e-3))
    while n > heap:  # the trickle: a grain now and then, longer than planned
        t += 0.08
        n -= 1
        rows.append((t, n, (n0 - n) * 1e-3))
    t_last = t
    while t < t_last + 0.5 - 1e-9:  # nothing leaves; the deck stops clog_time after the last exit
        t += dt
        rows.append((t, n, (n0 - n) * 1e-3))
    assert t_last - t_open > plan.last_exit_s  # the trickle outlasts the plan
    res = replay(plan, rows, wall_per_sim_s=0.5)
    tail = [r for r in res if r[0] > t_open + plan.discharge_s + 1e-9]
    assert tail
    for _, eta, _, since_exit in tail:
        # after the planned end: what the deck must still run, clog_time after the last exit, at the
        # measured rate (0.5 wall s per grain and simulated s) with the planned heap in the box
        assert eta == pytest.approx(max(0.5 - since_exit, 0.0) * 0.5 * heap, rel=1e-6, abs=1e-6)
    final = [r for r in res if r[0] > t_last + 1e-9]
    for _, eta, left, _ in final:  # in the final wait the ETA is the true wall time left
        assert eta == pytest.approx(left, rel=1e-6, abs=1e-6)
    assert res[-1][1] == pytest.approx(0.0, abs=1e-6)


def test_eta_counts_the_box_emptying_and_needs_a_plan():
    p = RunProgress(atoms_per_grain=1, grain_mass_kg=1e-3, n_grains_total=10)
    p.feed("1 0.1 10 0.0 0.0")
    p.sample(1.0)
    p.feed("2 0.2 10 0.0 0.0")
    p.sample(2.0)
    assert p.eta_s() is None  # no plan, no ETA
    plan = cost.Plan(settle_s=0.0, last_exit_s=1.0, clog_time_s=0.0, max_discharge_s=1.0, residual_grains=0,
                     steps=0, grain_steps=0, atoms_per_grain=1, step_overhead_grains=0.0)
    res = replay(plan, [(0.0, 100, 0.0)] + [(0.01 * k, 100 - k, 0.001 * k) for k in range(1, 40)], 1.0)
    t, e, _, _ = res[-1]
    # 61 grains emptying linearly to none in the 0.61 s planned: (61 + 0) / 2 grains × 0.61 s × 1 wall s
    assert e == pytest.approx(61 / 2 * (1.0 - 0.39), rel=1e-6)


def test_eta_ignores_the_engine_start_up_and_waits_for_a_measured_rate():
    plan = cost.Plan(settle_s=1.0, last_exit_s=1.0, clog_time_s=0.0, max_discharge_s=1.0, residual_grains=100,
                     steps=0, grain_steps=0, atoms_per_grain=1, step_overhead_grains=0.0)
    p = RunProgress(atoms_per_grain=1, grain_mass_kg=1e-3, n_grains_total=100, plan=plan)
    p.feed("SILOWF_PHASE settle")
    p.sample(0.0)
    p.feed("0 0.0 100 0.0 0.0")
    p.sample(100.0)  # 100 wall s of start-up (deck, insertion): no simulated time yet
    wall = 100.0
    for k in range(1, 6):  # then 1 wall s per 0.01 simulated s
        p.feed(f"{k} {0.01 * k} 100 0.0 0.0")
        wall += 1.0
        p.sample(wall)
        if wall - 101.0 < progress.MIN_RATE_SPAN_S:
            assert p.eta_s() is None  # too short a stepping span for a rate
    # 1.95 simulated s left (0.95 settle + 1.0 discharge) × 100 grains at 1 wall s per grain-second
    assert p.eta_s() == pytest.approx(0.95 * 100 + 1.0 * 100, rel=1e-6)


# ------------------------------------------------------------------ the throughput model per engine
def scene_with(engine="reference", **grains):
    d = canonical_scene(demo())
    d["engine"] = engine
    d["grains"] = {**d["grains"], **grains}
    return scene_from_dict(d)


def test_reference_model_per_grain_kind_and_threads():
    sphere = scene_with(shape="sphere", aspect_ratio=None)
    exact = scene_with(representation="exact")
    multi = scene_with()  # 3 spheres per rod
    one = [cost.default_throughput(s, 1).cpu_us_per_grain_step for s in (sphere, exact, multi)]
    assert one[0] == cost.REFERENCE_CPU_US_PER_GRAIN_STEP["sphere"]
    assert one[1] == cost.REFERENCE_CPU_US_PER_GRAIN_STEP["rod-exact"]
    assert one[2] == pytest.approx(one[0] * (1 + 2 * cost.REFERENCE_COST_PER_EXTRA_SPHERE))
    # threads cost CPU: 2 threads 1.6 × the CPU of one (measured), so the wall time falls by less than 2
    two = cost.default_throughput(exact, 2).cpu_us_per_grain_step
    assert two == pytest.approx(1.6 * one[1])
    assert cost.estimate(exact, 2, "reference")["wall_s"] > cost.estimate(exact, 1, "reference")["wall_s"] / 2
    m = cost.model(exact, 2, "reference")
    assert not m.calibrated and m.text().startswith("reference engine, rod-exact, 2 threads: 2.4 CPU µs")
    assert "uncalibrated on this host; default from this study's runs" in m.text()


def test_lammps_model_is_the_liggghts_table_times_the_measured_ratio():
    s = demo()
    lig = cost.default_throughput(s, 1, "liggghts").cpu_us_per_grain_step
    assert lig == cost.LIGGGHTS_US_PER_GRAIN_STEP[3][0]
    assert cost.default_throughput(s, 1, "lammps").cpu_us_per_grain_step == pytest.approx(
        lig * cost.LAMMPS_OVER_LIGGGHTS["rod"])
    assert cost.model(s, 1, "lammps").text().startswith("LAMMPS, rod-multisphere-3, 1 rank: ")
    buf = io.StringIO()
    cost.print_estimate(s, "liggghts", 2, stream=buf)
    assert "on 2 rank(s) (model: LIGGGHTS, rod-multisphere-3, 2 ranks:" in buf.getvalue()


def test_the_plan_of_a_sphere_fill_against_this_studys_runs():
    """The spheres-7 runs of campaigns/spheres-reference.yaml (2 964 spheres, D = 7 d*, 14 d* silo, reference
    engine): 2.63–2.77·10⁸ grain-steps measured; the residual heap 42–116 grains."""
    d = canonical_scene(demo())
    d.update(engine="reference", seed=2022)
    d["silo"] = {"diameter": "14 d*", "orifice_diameter": "7 d*"}
    d["grains"] = {"shape": "sphere", "diameter": "2.4 mm", "density": 1120, "fill_height": "1.2 D_silo"}
    d["contact"] = {"stiffness_factor": 2.0e4, "restitution": 0.9, "friction": 0.5}
    d["time"] = {"dt_fraction": 0.05, "max_settle_time": 2.0, "max_discharge_time": 12.0, "clog_time": 0.5,
                 "timeseries_interval": 0.002, "dump_interval": 0.05}
    p = cost.plan(scene_from_dict(d))
    assert 0.7 * 2.63e8 < p.grain_steps < 1.3 * 2.77e8
    assert 42 <= p.residual_grains <= 3 * 116


def tiny_reference_scene():
    return scene_from_dict({
        "name": "tiny-ref", "engine": "reference", "seed": 7,
        "silo": {"diameter": "8 d*", "orifice_diameter": "4 d*"},
        "grains": {"shape": "rod", "diameter": "2.4 mm", "aspect_ratio": 2, "representation": "exact", "count": 40},
        "contact": {"stiffness_factor": 2.0e3},
        "time": {"max_settle_time": 0.3, "max_discharge_time": 0.1, "clog_time": 0.05}, "measure": ["discharge"]})


def test_record_run_of_a_real_reference_run_stores_a_reference_entry(tmp_path, cache_home):
    from silowf.runner import run_scene

    s = tiny_reference_scene()
    summary = run_scene(s, tmp_path / "run", show_progress=False)
    assert summary["status"] == "finished" and summary["engine"] == "reference"
    (cache_home / "silowf" / cost.CACHE_FILE).unlink(missing_ok=True)  # the runner recorded it; again by hand
    t = cost.record_run(tmp_path / "run")
    stored = json.loads((cache_home / "silowf" / cost.CACHE_FILE).read_text())
    key = cost.throughput_key(s, 1)
    assert list(stored) == [key] and "|reference|rod-exact|np1" in key
    assert stored[key]["grains"] == 40 and stored[key]["source"] == "run"
    steps, work = cost.measured_work(tmp_path / "run", 1)
    assert t.cpu_us_per_grain_step == pytest.approx(
        max(summary["cpu_time_s"] - cost.STARTUP_S["reference"], 0.5 * summary["cpu_time_s"]) / work * 1e6)
    m = cost.model(s, 1)
    assert m.calibrated and "calibrated on this host by a finished run of 40 grains" in m.text()
    # a smaller run does not replace what a fill more than twice its size measured
    cost.store_throughput(key, cost.Throughput(9.0, "run", 1000))
    assert cost.record_run(tmp_path / "run").grains == 40
    assert cost.cached_throughput(key).cpu_us_per_grain_step == 9.0
