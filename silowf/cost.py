"""Estimated cost of a scene: a plan of the simulated time and the work (steps, grain-steps), times the
throughput of this host measured by a probe run or by the finished runs (cached per host).

The plan (:func:`plan`), SI units throughout:

* settle: the fall of the loose insertion cloud, √(2 h_insert / g), + 0.1 s of settling (the opening is
  counted in it);
* discharge: N − N_res grains leave, N_res being the residual heap of a flat-bottomed silo (a cone of slope
  :data:`HEAP_SLOPE` from the orifice edge up to the wall, at the scene's packing-fraction estimate); the
  last of them leaves after :data:`DISCHARGE_STRETCH` × (N − N_res) / Q_Beverloo (the bulk flow and the
  residual-heap trickle that follows it), then the deck waits ``clog_time`` with nothing leaving and stops;
  capped at ``max_discharge_time``;
* work: grain-steps = Σ over steps of the grains in the box — N during the settle, N_res + a fraction
  :data:`FLOWING_FRACTION` of the N − N_res flowing grains during the discharge.

The rods' constants are fitted to the finished runs of this project's test, CI and demo scenes (LIGGGHTS, LAMMPS
and the reference engine; 100–1500 grains, D/d* 4.5–7.5, D_silo/D 1.4–2; their ``discharge.csv``):
the residual heap is 0.8–1.7 × the unit-slope cone (median ≈ 1.2), the time of the last exit is
2.1–3.2 × (N − N_res) / Q_Beverloo for rods (≥ 400 grains), the flowing grains' mean fraction still in the box
0.30–0.37. They hold for this study's rods-7 runs (campaigns/spheres-reference.yaml, 2 766 exact rods L/d = 3,
reference engine, 4 runs: heap 0.79–0.91 × the planned one, last exit 2.2–2.9 ×, fraction 0.24–0.37; planned
grain-steps 1.03–1.15 × the measured). The spheres' constants are fitted to 12 μ = 0.5 sphere runs of 1 500–2 964
grains (spheres-7, 4 reference runs; the validation sweep, 4 reference and 4 LIGGGHTS runs; D/d* 6–7,
D_silo/D = 2): heap slope 0.17–1.1 (median 0.6), last exit 3.1–6.4 × (median 5.1), fraction 0.13–0.24 (0.15);
planned grain-steps 0.85–1.08 × the measured (the earlier constants, 1.2 and 8.0 from 200–300-sphere CI runs,
planned 1.43–1.78 ×). Small fills trickle relatively longer: 200–300 spheres took 6.9–10 × to their last exit.

CPU time = throughput × (grain-steps + :data:`STEP_OVERHEAD_ATOMS` / atoms per grain × steps) + start-up, and
wall time = CPU time / ranks (threads for the reference engine) on an idle host. The throughput model is per
engine (:class:`Model`): LIGGGHTS a table by spheres per grain and 1/2 ranks, LAMMPS that table × a measured
ratio, the reference engine per grain kind (sphere, exact rod, multisphere rod) and threads. LIGGGHTS costs per step about
as much as 260 more atoms, measured on the 2-core development host as the difference between 100-rod CI runs
(1.5–2.2 µs per atom-step) and the 1500-rod demo (0.85) run at the same time; with it, a 150-rod probe and
the demo (L/d 3, 3 spheres) measured 1.89 and 2.00 CPU µs per grain-step. The throughput is measured in CPU
time, so that a probe on a busy host still measures what an idle one does. It is kept (per engine,
representation, ranks, CPU model and CPU count) in in ``throughput.json`` of silowf's cache folder (``$SILOWF_CACHE_DIR``, else ``$XDG_CACHE_HOME/silowf``, else
``~/.cache/silowf``) by :func:`probe` (a
short real run of a small scene of the same grains) and :func:`record_run` (each finished run; a run does not
replace an entry measured on a fill more than :data:`SMALLER_RUN_FACTOR` × its own, whose start-up and
small-box effects weigh less). Without an entry the default model below is used, and the estimate says so.
"""

from __future__ import annotations

import json
import math
import os
import platform
import shutil
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Iterable, Protocol, TextIO

import numpy as np

from . import atomic
from .cachedir import cache_root
from .errors import InputError
from .resolved import ResolvedScene, load_resolved
from .scene import Scene, canonical_scene, resolve, scene_from_dict

#: spheres per grain → (wall µs/grain-step on 1 rank, on 2 ranks); LIGGGHTS-PUBLIC 3.8.0, settled silo,
#: 10 000 discharging steps (notes/engines.md). The default without a calibration of this host.
LIGGGHTS_US_PER_GRAIN_STEP = {1: (0.27, 0.16), 3: (0.69, 0.53), 5: (1.04, 0.71), 9: (1.53, 1.15)}
#: the reference engine without a calibration of this host: CPU µs per grain-step on one thread, per grain
#: kind, measured on this study's runs (one thread, a 2-core host loaded to 8–14 processes):
#: spheres 0.90–1.13, median 1.00 (campaigns/spheres-reference.yaml: spheres-7, 2 964 spheres, 4 runs, and its
#: validation sweep, 1 500 spheres, 4 runs); exact spherocylinders L/d = 3 1.43–1.57, median 1.51 (rods-7,
#: 2 766 rods, 4 runs; other L/d not measured)
REFERENCE_CPU_US_PER_GRAIN_STEP = {"sphere": 1.0, "rod-exact": 1.5}
#: reference-engine multisphere rods: the sphere's cost × (1 + this × (spheres per rod − 1)) (one run: 400 rods
#: of 3 spheres at 1.04 µs against 0.73 for 250 spheres on the same host)
REFERENCE_COST_PER_EXTRA_SPHERE = 0.2
#: reference engine: extra CPU per grain-step per thread beyond the first (benchmarks/results/reference_speed.csv,
#: 1 000 rods settled and discharging, 2 sessions on the loaded 2-core host: 2 threads cost 1.08–7.1 × the CPU of
#: one, median ≈ 1.6, and no wall time was gained); beyond 2 threads not measured, extrapolated linearly
REFERENCE_THREAD_CPU_EXCESS = 0.6
#: LAMMPS CPU per grain-step over the LIGGGHTS table's, per grain shape (docs/lammps.md, "Speed": 1 500
#: spheres 1.5 (CPU); 400 rods of 3 spheres 0.63 (wall))
LAMMPS_OVER_LIGGGHTS = {"sphere": 1.5, "rod": 0.63}
ENGINE_NAMES = {"liggghts": "LIGGGHTS", "lammps": "LAMMPS", "reference": "reference engine"}
#: where the default throughput of each engine comes from (said by the estimate when uncalibrated)
DEFAULT_SOURCES = {"liggghts": "the LIGGGHTS-PUBLIC 3.8.0 table of an idle host",
                   "lammps": "the LIGGGHTS table × the measured LAMMPS/LIGGGHTS ratio",
                   "reference": "from this study's runs on a loaded 2-core host"}
BEVERLOO_C, BEVERLOO_K = 0.58, 1.4  # spheres (notes/physics.md: C ≈ 0.58, k ≈ 1.3–1.5)
#: residual heap: slope of its cone (tan of the angle from the orifice edge to the wall), per shape, fitted
#: (see above)
HEAP_SLOPE = {"rod": 1.2, "sphere": 0.6}
#: time of the last exit after the opening / ((N − N_res) / Q_Beverloo), per grain shape (fitted)
DISCHARGE_STRETCH = {"rod": 2.8, "sphere": 5.0}
#: mean fraction of the flowing grains still in the box until the last exit, per shape (fitted)
FLOWING_FRACTION = {"rod": 0.33, "sphere": 0.15}
#: settling after the fall of the insertion cloud, with the opening [s]
SETTLE_EXTRA_S = 0.1
#: per-step cost in atom equivalents (LIGGGHTS measured; the others not measured: 0)
STEP_OVERHEAD_ATOMS = {"liggghts": 260.0}
#: CPU seconds of a run that do not scale with its work (engine start-up, insertion, post-processing)
STARTUP_S = {"liggghts": 2.3, "lammps": 2.3, "reference": 0.5}
#: the probe: grains, silo and orifice (in d*), its discharge and clog times [s], its wall-time limit [s]
PROBE_GRAINS, PROBE_SILO_D_STAR, PROBE_ORIFICE_D_STAR = 150, 10, 5
PROBE_DISCHARGE_S, PROBE_CLOG_S, PROBE_WALL_S = 0.4, 0.1, 120.0
#: a probe is run before a run only when the uncalibrated estimate exceeds this many wall seconds
PROBE_WORTH_S = 120.0
CACHE_FILE = "throughput.json"
#: a finished run keeps the cached entry when that was measured on more than this many times its grains
SMALLER_RUN_FACTOR = 2.0

#: what the accuracy–cost study's runs covered: kn/(m_p g/d), dt/t_c, L/d (100–300 grains), multisphere
#: spheres per grain
MEASURED_RANGE = {"stiffness_factor": (1e3, 2e5), "dt_fraction": (0.01, 0.063), "aspect_ratio": (3.0, 6.1),
                  "spheres_per_grain": (2, 17)}


@dataclass(frozen=True)
class Plan:
    """Planned simulated time [s] and work of a run (see the module's text)."""

    settle_s: float
    last_exit_s: float  #: after the opening
    clog_time_s: float
    max_discharge_s: float
    residual_grains: int
    steps: float
    grain_steps: float
    atoms_per_grain: int
    step_overhead_grains: float  #: the engine's per-step cost in grains (:data:`STEP_OVERHEAD_ATOMS`)

    @property
    def discharge_s(self) -> float:
        return min(self.last_exit_s + self.clog_time_s, self.max_discharge_s)

    @property
    def simulated_s(self) -> float:
        return self.settle_s + self.discharge_s


@dataclass(frozen=True)
class Throughput:
    """CPU µs per grain-step, all ranks or threads together (the per-step overhead counted as grains), and
    where it comes from."""

    cpu_us_per_grain_step: float
    source: str  #: 'probe', 'run' (a finished run), or 'default' (uncalibrated)
    grains: int = 0  #: grains of the run that measured it
    measured_unix: float = 0.0


def beverloo_rate_kg_s(r: ResolvedScene) -> float:
    """Beverloo's W = C ρ_b √g (D − k d*)^{5/2} [kg/s] of a resolved scene (D − k d* at least d*/2)."""
    g, s = r.grains, r.silo
    rho_b = g.packing_fraction_estimate * g.density_kg_m3
    width = max(s.orifice_diameter_m - BEVERLOO_K * g.d_star_m, 0.5 * g.d_star_m)
    return float(BEVERLOO_C * rho_b * math.sqrt(r.gravity_m_per_s2) * width ** 2.5)


def residual_grains(r: ResolvedScene) -> int:
    """Grains of the residual heap: a cone of slope :data:`HEAP_SLOPE` (per shape) around the orifice, at most
    all."""
    g, s = r.grains, r.silo
    R, Ro = s.diameter_m / 2, s.orifice_diameter_m / 2
    cone = 2 * math.pi * HEAP_SLOPE[g.shape] * (R ** 3 / 3 - Ro * R ** 2 / 2 + Ro ** 3 / 6)
    return min(g.count, int(round(cone * g.packing_fraction_estimate / g.volume_m3)))


def plan(scene: Scene, engine: str | None = None) -> Plan:
    """The simulated time and work the scene will take on its engine (module text)."""
    scene = scene if engine is None else scene.model_copy(update={"engine": engine})
    r = resolve(scene)
    g, dt = r.grains, r.time.dt_s
    settle = min(math.sqrt(2.0 * g.insert_height_m / r.gravity_m_per_s2) + SETTLE_EXTRA_S,
                 scene.time.max_settle_time)
    n, n_res = g.count, residual_grains(r)
    q = beverloo_rate_kg_s(r) / g.mass_kg  # grains/s
    last = DISCHARGE_STRETCH[g.shape] * (n - n_res) / q
    p = Plan(settle, last, scene.time.clog_time, scene.time.max_discharge_time, n_res, 0.0, 0.0,
             g.spheres_per_rod, _overhead_grains(scene.engine, g.spheres_per_rod))
    t_flow = min(last, p.discharge_s)
    grain_s = n * settle + n_res * p.discharge_s + FLOWING_FRACTION[g.shape] * (n - n_res) * t_flow
    return Plan(**{**asdict(p), "steps": p.simulated_s / dt, "grain_steps": grain_s / dt})


# ------------------------------------------------------------------ the throughput cache
def cache_path() -> Path:
    """``throughput.json`` in silowf's cache folder (:func:`silowf.cachedir.cache_root`)."""
    return cache_root() / CACHE_FILE


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text(errors="replace").splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def grain_kind(scene: Scene) -> str:
    """'sphere', 'rod-exact', 'rod-superquadric' or 'rod-multisphere-<n>': what the throughput depends on."""
    g = scene.grains
    return "sphere" if g.shape == "sphere" else f"rod-{g.representation}" + (
        f"-{g.spheres_per_rod}" if g.representation == "multisphere" else "")


def throughput_key(scene: Scene, ranks: int, engine: str | None = None) -> str:
    """Cache key: CPU model and count, engine, grain representation, ranks."""
    return f"{_cpu_model()} x{os.cpu_count()}|{engine or scene.engine}|{grain_kind(scene)}|np{ranks}"


def _read_cache() -> dict[str, Any]:
    try:
        d = json.loads(cache_path().read_text())
    except (OSError, ValueError):
        return {}
    return d if isinstance(d, dict) else {}


def cached_throughput(key: str) -> Throughput | None:
    e = _read_cache().get(key)
    try:
        return Throughput(**e) if isinstance(e, dict) else None
    except TypeError:
        return None


def store_throughput(key: str, t: Throughput) -> None:
    """Write one entry (replacing the key's older one); a cache that cannot be written is skipped."""
    d = _read_cache()
    d[key] = asdict(t)
    try:
        atomic.write_json(cache_path(), d)
    except OSError as e:
        print(f"estimate: cannot write the throughput cache {cache_path()}: {e.strerror or e}", file=sys.stderr)


def default_throughput(scene: Scene, ranks: int, engine: str | None = None) -> Throughput:
    """The engine's throughput model without a calibration of this host (CPU µs per grain-step, all ranks or
    threads together): :data:`REFERENCE_CPU_US_PER_GRAIN_STEP` by grain kind and threads for the reference
    engine, :data:`LIGGGHTS_US_PER_GRAIN_STEP` by spheres per grain and ranks (× :data:`LAMMPS_OVER_LIGGGHTS`
    for LAMMPS)."""
    engine = engine or scene.engine
    ranks = max(1, ranks)
    sp = resolve(scene).grains.spheres_per_rod
    if engine == "reference":
        kind = grain_kind(scene)
        one = REFERENCE_CPU_US_PER_GRAIN_STEP.get(kind) or REFERENCE_CPU_US_PER_GRAIN_STEP["sphere"] * (
            1 + REFERENCE_COST_PER_EXTRA_SPHERE * (sp - 1))
        return Throughput(one * (1 + REFERENCE_THREAD_CPU_EXCESS * (ranks - 1)), "default")
    n = sorted(LIGGGHTS_US_PER_GRAIN_STEP)
    ys = [LIGGGHTS_US_PER_GRAIN_STEP[k][0 if ranks <= 1 else 1] * ranks for k in n]
    us = float(np.interp(sp, n, ys, right=ys[-1] * sp / n[-1]))
    return Throughput(us * (LAMMPS_OVER_LIGGGHTS[scene.grains.shape] if engine == "lammps" else 1.0), "default")


@dataclass(frozen=True)
class Model:
    """The throughput model an estimate uses: engine, grain kind (:func:`grain_kind`), ranks (threads for the
    reference engine) and the throughput with where it comes from."""

    engine: str
    grains: str
    ranks: int
    throughput: Throughput

    @property
    def calibrated(self) -> bool:
        return self.throughput.source != "default"

    def text(self) -> str:
        t = self.throughput
        unit = "thread" if self.engine == "reference" else "rank"
        how = (f"calibrated on this host by {'a probe' if t.source == 'probe' else 'a finished run'} of {t.grains} "
               f"grains" if self.calibrated else f"uncalibrated on this host; default {DEFAULT_SOURCES[self.engine]}")
        return (f"{ENGINE_NAMES[self.engine]}, {self.grains}, {self.ranks} {unit}{'s' if self.ranks > 1 else ''}: "
                f"{t.cpu_us_per_grain_step:.3g} CPU µs per grain-step ({how})")


def model(scene: Scene, ranks: int, engine: str | None = None) -> Model:
    """This host's measured throughput for the scene's engine, grains and ranks, else the default model's."""
    engine = engine or scene.engine
    t = cached_throughput(throughput_key(scene, ranks, engine)) or default_throughput(scene, ranks, engine)
    return Model(engine, grain_kind(scene), ranks, t)


def throughput(scene: Scene, ranks: int, engine: str | None = None) -> Throughput:
    """:func:`model`'s throughput."""
    return model(scene, ranks, engine).throughput


class _PlannedRun(Protocol):
    @property
    def scene(self) -> Scene: ...
    @property
    def ranks(self) -> int: ...


def campaign_models(runs: Iterable[_PlannedRun]) -> list[tuple[Model, int]]:
    """The throughput models a campaign's runs (objects with ``scene`` and ``ranks``) use, each with its count of
    runs, most runs first."""
    counts: dict[Model, int] = {}
    for r in runs:
        m = model(r.scene, r.ranks)
        counts[m] = counts.get(m, 0) + 1
    return sorted(counts.items(), key=lambda mc: -mc[1])


# ------------------------------------------------------------------ measuring it
def _overhead_grains(engine: str, atoms_per_grain: int) -> float:
    return STEP_OVERHEAD_ATOMS.get(engine, 0.0) / max(1, atoms_per_grain)


def measured_work(run_dir: Path, atoms_per_grain: int) -> tuple[int, float]:
    """(steps, grain-steps) a run did, from the thermo rows of its engine log."""
    from .progress import RunProgress
    from .rundir import ENGINE_LOG

    p = RunProgress(atoms_per_grain=atoms_per_grain, grain_mass_kg=1.0, n_grains_total=0)
    step0, grains0, work = 0, 0, 0.0
    with open(run_dir / ENGINE_LOG, errors="replace") as fh:
        for line in fh:
            if p.feed(line) and p.step > step0:
                work += grains0 * (p.step - step0)
                step0 = p.step
            grains0 = p.grains_in_silo
    return step0, work


def record_run(run_dir: str | os.PathLike[str], source: str = "run") -> Throughput | None:
    """Store the throughput a finished (or wall-time-stopped) run measured: its engine CPU time less the
    start-up, over its grain-steps and per-step overhead. None if the run lacks what is needed."""
    from .rundir import RESOLVED_NAME, SCENE_COPY, read_summary
    from .scene import load_scene

    run_dir = Path(run_dir)
    s = read_summary(run_dir) or {}
    cpu, engine, ranks = s.get("cpu_time_s"), s.get("engine"), s.get("ranks", 1)
    try:
        scene = load_scene(run_dir / SCENE_COPY)
        record = load_resolved(run_dir / RESOLVED_NAME)
        atoms, grains = record.atoms_per_grain, record.grains.count
        steps, work = measured_work(run_dir, atoms)
    except (OSError, ValueError, KeyError, TypeError, InputError):
        return None
    if not isinstance(cpu, (int, float)) or not isinstance(engine, str) or steps <= 0 or work <= 0:
        return None
    busy = max(cpu - STARTUP_S.get(engine, 0.0), 0.5 * cpu)
    t = Throughput(busy / (work + _overhead_grains(engine, atoms) * steps) * 1e6, source, grains, time.time())
    key = throughput_key(scene, int(ranks), engine)
    old = cached_throughput(key)
    if old is None or old.grains <= SMALLER_RUN_FACTOR * grains:
        store_throughput(key, t)
    return t


def probe_scene(scene: Scene) -> Scene:
    """A small scene of the same engine, grains, contact law and time step: :data:`PROBE_GRAINS` grains in
    a silo :data:`PROBE_SILO_D_STAR` d* wide, its discharge cut short."""
    d = canonical_scene(scene)
    d["name"] = "throughput-probe"
    d["silo"] = {"diameter": f"{PROBE_SILO_D_STAR} d*", "orifice_diameter": f"{PROBE_ORIFICE_D_STAR} d*"}
    d["grains"] = {**d["grains"], "count": PROBE_GRAINS, "fill_height": None}
    d["time"] = {**d["time"], "max_discharge_time": PROBE_DISCHARGE_S, "clog_time": PROBE_CLOG_S}
    d["measure"] = ["discharge"]
    return scene_from_dict(d, source="throughput probe")


def probe(scene: Scene, ranks: int, stream: TextIO | None = None) -> Throughput | None:
    """Run :func:`probe_scene` (at most :data:`PROBE_WALL_S`) in a temporary directory of the cache folder,
    store and return the throughput it measured (None if the probe failed)."""
    from .errors import SilowfError
    from .runner import run_scene

    stream = stream or sys.stderr
    cache_path().parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="probe-", dir=cache_path().parent))
    print(f"estimate: measuring this host's throughput ({PROBE_GRAINS} grains, ≤ {PROBE_WALL_S:.0f} s; cached "
          f"in {cache_path()})", file=stream)
    try:
        try:
            run_scene(probe_scene(scene), tmp / "run", ranks=ranks, wall_time_limit_s=PROBE_WALL_S,
                      show_progress=False)
        except SilowfError:
            pass  # stopped at the wall-time limit: what it did is measured all the same
        return record_run(tmp / "run", source="probe")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


# ------------------------------------------------------------------ the estimate
def estimate(scene: Scene, ranks: int = 1, engine: str | None = None) -> dict[str, float]:
    """Plan and CPU / wall seconds on this host when idle: simulated_s, steps, grain_steps, wall_s, cpu_s,
    cpu_s_per_sim_s, residual_grains, beverloo_rate_kg_s, cpu_us_per_grain_step, calibrated (1.0 or 0.0)."""
    engine = engine or scene.engine
    p = plan(scene, engine)
    t = throughput(scene, ranks, engine)
    work = p.grain_steps + p.step_overhead_grains * p.steps
    cpu = t.cpu_us_per_grain_step * work * 1e-6 + STARTUP_S.get(engine, 0.0)
    wall = cpu / max(1, min(ranks, os.cpu_count() or 1))
    return {"simulated_s": p.simulated_s, "steps": p.steps, "grain_steps": p.grain_steps, "wall_s": wall,
            "cpu_s": cpu, "cpu_s_per_sim_s": cpu / p.simulated_s if p.simulated_s else math.nan,
            "residual_grains": p.residual_grains, "beverloo_rate_kg_s": beverloo_rate_kg_s(resolve(scene)),
            "cpu_us_per_grain_step": t.cpu_us_per_grain_step, "calibrated": float(t.source != "default")}


def calibrate(scene: Scene, ranks: int, engine: str | None = None, stream: TextIO | None = None) -> None:
    """Run :func:`probe` once per host, engine and grains, when the uncalibrated run is worth it."""
    engine = engine or scene.engine
    key = throughput_key(scene, ranks, engine)
    if cached_throughput(key) is None and estimate(scene, ranks, engine)["wall_s"] > PROBE_WORTH_S:
        probe(scene, ranks, stream)


def outside_measured(scene: Scene, engine: str | None = None) -> list[str]:
    """Why the scene lies far (> 3× or outside the resolution range) from what the accuracy study covered."""
    r = resolve(scene)
    engine = engine or scene.engine
    why = []
    k = r.contact.stiffness_factor
    lo, hi = MEASURED_RANGE["stiffness_factor"]
    if not lo / 3 <= k <= 3 * hi:
        why.append(f"kn = {k:g} m_p g/d (measured {lo:g}–{hi:g})")
    f = r.time.dt_s / r.time.contact_time_s
    lo, hi = MEASURED_RANGE["dt_fraction"]
    if not lo / 3 <= f <= hi * 1.5:
        why.append(f"dt = {f:.3g} t_c (measured {lo:g}–{hi:g} t_c)")
    a = r.grains.aspect_ratio
    lo, hi = MEASURED_RANGE["aspect_ratio"]
    if r.grains.shape == "rod" and not lo / 2 <= a <= hi * 1.5:
        why.append(f"L/d = {a:g} (measured {lo:g}–{hi:g})")
    sp = r.grains.spheres_per_rod
    if engine == "liggghts" and sp > MEASURED_RANGE["spheres_per_grain"][1]:
        why.append(f"{sp} spheres per grain (measured ≤ {MEASURED_RANGE['spheres_per_grain'][1]})")
    return why


def print_estimate(scene: Scene, engine: str, ranks: int, stream: TextIO | None = None, probe_first: bool = False) -> None:
    """One line on stderr; ``probe_first``: calibrate this host first (:func:`calibrate`). A warning when the
    scene lies far outside what the accuracy study covered."""
    stream = stream or sys.stderr
    if probe_first:
        calibrate(scene, ranks, engine, stream)
    e = estimate(scene, ranks, engine)
    m = model(scene, ranks, engine)
    unit = "thread(s)" if m.engine == "reference" else "rank(s)"
    hint = "" if m.calibrated else "; 'silowf run' measures this host's"
    print(f"estimate: ≈ {e['simulated_s']:.3g} s simulated, {e['steps']:.3g} steps, {e['grain_steps']:.3g} "
          f"grain-steps, ≈ {e['cpu_s']:.3g} CPU-s ({e['cpu_s_per_sim_s']:.3g} CPU-s per simulated s, "
          f"{e['cpu_s'] / 3600:.3g} CPU-h), ≈ {e['wall_s']:.3g} s wall on {ranks} {unit} (model: {m.text()}{hint}; "
          f"a busy host takes longer)",
          file=stream)
    why = outside_measured(scene, engine)
    if why:
        print("estimate: warning: far outside the accuracy–cost study's measured range: " + "; ".join(why),
              file=stream)
