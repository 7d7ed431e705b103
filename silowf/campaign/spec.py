"""Campaign files: a base scene plus sweeps → a validated list of runs, each identified by its scene hash.

A campaign file (YAML, loaded safely) looks like::

    name: ci                              # optional; default: the file's stem
    base: scenes/ci-spheres.yaml          # a scene file (relative to this file, inside its folder) or a mapping
    set: {grains.count: 150}              # overrides applied to every case
    grid:                                 # cartesian product
      silo.orifice_diameter: ["4 d*", "5 d*"]
    zip:                                  # lists of equal length that vary together (a list of such groups
      grains.shape: [sphere, rod]         #   multiplies with the grid)
      grains.aspect_ratio: [1, 3]
    cases:                                # explicit cases (each a mapping of overrides), × grid × zip
      - {contact.friction: 0.5}
    repeats: 2                            # distinct seeds: seed, seed + 1, … (or give ``seeds: [...]``), or
                                          #   adaptive: {min: 3, max: 16, until_ci_halfwidth: 0.05, step: 1}
    overrides:                            # per-case adjustments, applied where every ``where`` key matches
      - where: {grains.aspect_ratio: 3}
        set: {grains.spheres_per_rod: 3}
        repeats: 4
    exclude:                              # drop cases matching every key of one mapping
      - {grains.shape: sphere, silo.orifice_diameter: "4 d*"}
    sweeps: [...]                         # instead of top-level grid/zip/cases: a union of blocks, each with
                                          #   its own set/grid/zip/cases/repeats/seeds
    ranks_per_run: 1
    executor: {kind: local, max_parallel: 2, wall_time_limit_s: 3600, hang_timeout_s: 600}
    cluster: {kind: slurm, cores: 16, memory: 64GB, walltime: "04:00:00", queue: normal, jobs: 4,
              job_script_prologue: ["module load liggghts"]}

Keys address scene fields with dotted paths; a ``null`` value removes the key (the scene default applies).
Every case is validated as a :class:`~silowf.scene.Scene` before anything runs; its identity (run id) is
:func:`~silowf.scene.scene_hash` of the resolved scene, so key order, units and number formatting do not
matter and any physical change gives a new id.
"""

from __future__ import annotations

import collections
import copy
import itertools
import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from ..errors import InputError
from ..scene import Scene, canonical_scene, resolve, scene_from_dict, scene_hash
from ..yamlfile import load_yaml_mapping
from .keys import check_key, fmt, get_path, norm, set_path
from .schema import SCHEDULER, AdaptiveRepeats, BlockSpec, CampaignFile, ClusterSpec, ExecutorSpec, format_error

#: ``SCHEDULER`` and ``ClusterSpec`` stay importable from here (the campaign CLI and executors use them).
__all__ = ["MAX_REPEATS", "MAX_RUNS", "SCHEDULER", "AdaptiveRepeats", "Campaign", "ClusterSpec", "ExecutorSpec",
           "RunSpec", "campaign_from_dict", "load_campaign", "resolve_base_path"]

MAX_RUNS = 100_000   # runs (cases × repeats or seeds) in one campaign, decided before any scene is validated
MAX_REPEATS = 1000


# ---------------------------------------------------------------------------------------------------
# Expanded campaign


@dataclass
class RunSpec:
    """One run of the campaign: a validated scene, its identity and where it came from."""

    run_id: str                 # scene_hash of the resolved scene
    case_id: str                # hash of the case without its seed: groups the repeats
    case_index: int             # 0-based index of the case in expansion order
    repeat: int                 # 0-based repeat index
    seed: int
    label: str                  # readable: swept values
    params: dict[str, Any]      # dotted key → value as written, for every swept key
    scene: Scene
    ranks: int = 1
    derived: dict[str, float] = field(default_factory=dict)
    sweep: str | None = None    # the name of the sweep block it came from (None: unnamed)

    def scene_data(self) -> dict[str, Any]:
        return canonical_scene(self.scene)


@dataclass
class Campaign:
    """A campaign file, expanded and validated."""

    name: str
    path: Path | None
    runs: list[RunSpec]
    param_keys: list[str]
    spec: CampaignFile
    duplicates: int = 0
    n_cases: int = 0
    #: adaptive repeats: case_id → its rule; ``runs`` holds each such case's floor (``min`` seeds) and
    #: ``reserve`` its further seeds up to ``max``, in seed order, which :mod:`.adaptive` adds as decided
    adaptive: dict[str, AdaptiveRepeats] = field(default_factory=dict)
    reserve: list[RunSpec] = field(default_factory=list)

    @property
    def executor(self) -> ExecutorSpec:
        return self.spec.executor

    @property
    def cluster(self) -> ClusterSpec | None:
        return self.spec.cluster

    @property
    def ranks_per_run(self) -> int:
        return self.spec.ranks_per_run

    def default_out_root(self) -> Path:
        if self.path is None:
            raise InputError("campaign: an inline campaign needs an explicit output folder (-o)")
        return self.path.parent / f"{self.path.stem}.out"

    def by_id(self) -> dict[str, RunSpec]:
        return {r.run_id: r for r in self.runs}

    def sweep_names(self) -> list[str]:
        """Names of the named sweep blocks, in file order (a name given to several blocks once)."""
        return list(dict.fromkeys(r.sweep for r in self.runs if r.sweep is not None))

    def select_sweeps(self, names: list[str]) -> Campaign:
        """The same campaign restricted to the runs of the named sweep blocks (run identities unchanged).

        InputError (exit 2) names any unknown sweep and lists the known ones."""
        known = self.sweep_names()
        unknown = [n for n in names if n not in known]
        if unknown:
            raise InputError(f"--sweep: no sweep named {', '.join(map(repr, unknown))} in campaign {self.name} "
                             f"(its named sweeps: {', '.join(known) or 'none'})")
        runs = [r for r in self.runs if r.sweep in names]
        return replace(self, runs=runs, n_cases=len({r.case_index for r in runs}),
                       reserve=[r for r in self.reserve if r.sweep in names])


# ---------------------------------------------------------------------------------------------------
# Loading


def resolve_base_path(campaign_path: Path, ref: str) -> Path:
    """``base:`` path: relative to the campaign file and inside its folder tree (no absolute paths, no '..')."""
    where = f"{campaign_path}: base"
    if not ref.strip():
        raise InputError(f"{where}: empty path")
    p = Path(ref)
    if p.is_absolute() or ref.startswith("~"):
        raise InputError(f"{where}: {ref!r} must be a path relative to the campaign file's folder")
    if ".." in p.parts:
        raise InputError(f"{where}: {ref!r} may not contain '..' (the base scene must lie in the campaign "
                         "file's folder or below it)")
    root = campaign_path.resolve().parent
    full = (root / p).resolve()
    if not full.is_relative_to(root):
        raise InputError(f"{where}: {ref!r} resolves to {full}, outside {root} (a symbolic link?)")
    if not full.exists():
        raise InputError(f"{where}: no such scene file {ref!r} (looked for {full})")
    return full


def load_campaign(path: str | Path) -> Campaign:
    """Read, validate and expand a campaign file. InputError (exit 2) names the key or the case."""
    path = Path(path)
    data = load_yaml_mapping(path)
    return campaign_from_dict(data, path=path)


def campaign_from_dict(data: Any, path: Path | None = None, source: str | None = None) -> Campaign:
    source = source or (str(path) if path else "campaign")
    if not isinstance(data, dict):
        raise InputError(f"{source}: the top level must be a mapping (got {type(data).__name__})")
    try:
        spec = CampaignFile.model_validate(data)
    except ValidationError as err:
        raise InputError(format_error(err, source)) from None
    if isinstance(spec.base, str):
        if path is None:
            raise InputError(f"{source}: base: a path needs a campaign file to be relative to")
        bpath = resolve_base_path(path, spec.base)
        base = load_yaml_mapping(bpath)
        base_src = f"{source}: base {spec.base}"
        if not isinstance(base, dict):
            raise InputError(f"{base_src}: the top level must be a mapping of scene keys")
    else:
        base = copy.deepcopy(spec.base)
        base_src = f"{source}: base"
    # The base alone must be a valid scene (clear error before any sweep is blamed).
    base_scene = scene_from_dict(base, source=base_src)
    name = spec.name or (path.stem if path else base_scene.name)
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,47}", name):
        name = re.sub(r"[^A-Za-z0-9_.-]", "-", name)[:48].strip("-.") or "campaign"
    return _expand(spec, base, base_scene, name, path, source)


@dataclass
class _PlannedCase:
    """One case after exclude and overrides, before its runs are validated."""

    index: int
    data: dict[str, Any]        # the scene mapping (seed and name are set per run)
    label: str
    params: dict[str, Any]
    seeds: list[int]
    sweep: str | None
    adaptive: AdaptiveRepeats | None = None   # then ``seeds`` runs to its max; those past min are the reserve


def _check_overrides(ov: dict[str, Any], where: str) -> dict[tuple[str, ...], Any]:
    return {check_key(k, where): v for k, v in ov.items()}


def _zip_groups(z: Any) -> list[dict[str, list[Any]]]:
    if isinstance(z, dict):
        return [z] if z else []
    return [g for g in z if g]


def _check_seeds(seeds: list[int] | None, where: str) -> None:
    if seeds is None:
        return
    if not seeds:
        raise InputError(f"{where}: seeds: give at least one seed")
    repeated = [s for s, n in collections.Counter(seeds).items() if n > 1]
    if repeated:
        raise InputError(f"{where}: seeds: must be distinct (given more than once: "
                         f"{', '.join(map(str, repeated[:10]))}{' …' if len(repeated) > 10 else ''})")
    for s in seeds:
        if not 1 <= s < 2 ** 31:
            raise InputError(f"{where}: seeds: {s} is not within 1–2147483647")


def _check_run_count(n: int, source: str, counted: str) -> None:
    """InputError when ``n`` runs (``counted``: how they were counted) exceed MAX_RUNS."""
    if n > MAX_RUNS:
        raise InputError(f"{source}: {counted} come to at least {n} runs; at most {MAX_RUNS} runs are allowed in "
                         "one campaign (fewer cases or repeats, or split the file)")


def _check_repeats(n: int | AdaptiveRepeats | None, where: str) -> None:
    if isinstance(n, AdaptiveRepeats):
        if not 2 <= n.min <= MAX_REPEATS:
            raise InputError(f"{where}: repeats: min: must be within 2–{MAX_REPEATS} (got {n.min}; the confidence "
                             "interval needs two seeds)")
        if not n.min <= n.max <= MAX_REPEATS:
            raise InputError(f"{where}: repeats: max: must be within min–{MAX_REPEATS}, i.e. {n.min}–{MAX_REPEATS} "
                             f"(got {n.max})")
        if not 1 <= n.step <= MAX_REPEATS:
            raise InputError(f"{where}: repeats: step: must be within 1–{MAX_REPEATS} (got {n.step})")
    elif n is not None and not 1 <= n <= MAX_REPEATS:
        raise InputError(f"{where}: repeats: must be within 1–{MAX_REPEATS} (got {n})")


def _seed_count(repeats: int | AdaptiveRepeats) -> int:
    """Runs a case may come to: its repeats, or an adaptive rule's cap."""
    return repeats.max if isinstance(repeats, AdaptiveRepeats) else repeats


def _expand(spec: CampaignFile, base: dict[str, Any], base_scene: Scene, name: str, path: Path | None,
            source: str) -> Campaign:
    top_sweep = bool(spec.grid or _zip_groups(spec.zip) or spec.cases)
    if spec.sweeps is not None and top_sweep:
        raise InputError(f"{source}: give either 'sweeps' (a list of blocks) or top-level grid/zip/cases, "
                         "not both")
    _check_repeats(spec.repeats, source)
    _check_seeds(spec.seeds, source)
    if spec.seeds is not None and "repeats" in spec.model_fields_set:
        raise InputError(f"{source}: give either 'repeats' or 'seeds', not both")
    if spec.sweeps is not None:
        if not spec.sweeps:
            raise InputError(f"{source}: sweeps: the list is empty")
        blocks = spec.sweeps
    else:
        blocks = [BlockSpec(grid=spec.grid, zip=spec.zip, cases=spec.cases)]
    global_set = _check_overrides(spec.set, f"{source}: set")
    overrides = []
    for i, o in enumerate(spec.overrides):
        w = f"{source}: overrides[{i}]"
        if not o.where:
            raise InputError(f"{w}: where: give the keys a case must match (use 'set' at the top level to "
                             "change every case)")
        _check_repeats(o.repeats, w)
        _check_seeds(o.seeds, w)
        overrides.append((o, _check_overrides(o.where, f"{w}: where"), _check_overrides(o.set, f"{w}: set")))
    excludes = [_check_overrides(x, f"{source}: exclude[{i}]") for i, x in enumerate(spec.exclude)]

    # Cases: list of (block index, overrides dict of path → value, repeats, seeds)
    param_keys: list[str] = []

    def note(k: str) -> None:
        if k not in param_keys:
            param_keys.append(k)

    raw_cases: list[tuple[int, dict[tuple[str, ...], Any], int | None, list[int] | None, str | None]] = []
    nominal_runs = 0
    for bi, b in enumerate(blocks):
        w = f"{source}: sweeps[{bi}]" if spec.sweeps is not None else source
        _check_repeats(b.repeats, w)
        _check_seeds(b.seeds, w)
        if b.repeats is not None and b.seeds is not None:
            raise InputError(f"{w}: give either 'repeats' or 'seeds', not both")
        bset = _check_overrides(b.set, f"{w}: set")
        grid = {}
        for k, vals in b.grid.items():
            grid[check_key(k, f"{w}: grid")] = vals
            if not vals:
                raise InputError(f"{w}: grid: '{k}' has an empty list")
        groups = []
        for g in _zip_groups(b.zip):
            lens = {k: len(v) for k, v in g.items()}
            if len(set(lens.values())) != 1:
                raise InputError(f"{w}: zip: the lists must have the same length (got "
                                 f"{', '.join(f'{k}: {n}' for k, n in lens.items())})")
            if not next(iter(lens.values())):
                raise InputError(f"{w}: zip: empty lists")
            groups.append({check_key(k, f"{w}: zip"): v for k, v in g.items()})
        cases = [_check_overrides(c, f"{w}: cases[{ci}]") for ci, c in enumerate(b.cases)] or [{}]
        dims = [len(cases)] + [len(next(iter(g.values()))) for g in groups] + [len(v) for v in grid.values()]
        seeds = b.seeds or spec.seeds
        nominal_runs += math.prod(dims) * (len(seeds) if seeds else
                                           _seed_count(b.repeats if b.repeats is not None else spec.repeats))
        _check_run_count(nominal_runs, source, "the cases × repeats/seeds (counted before exclude and overrides)")
        if spec.sweeps is not None and len(blocks) > 1:
            for k in bset:
                note(".".join(k))
        for c in cases:
            for k in c:
                note(".".join(k))
        for g in groups:
            for k in g:
                note(".".join(k))
        for k in grid:
            note(".".join(k))
        grid_keys = list(grid)
        for case in cases:
            zip_choices = [[{k: g[k][i] for k in g} for i in range(len(next(iter(g.values()))))] for g in groups]
            for zc in itertools.product(*zip_choices):
                for gv in itertools.product(*[grid[k] for k in grid_keys]):
                    ov: dict[tuple[str, ...], Any] = {}
                    ov.update(global_set)
                    ov.update(bset)
                    ov.update(case)
                    for z in zc:
                        ov.update(z)
                    ov.update(dict(zip(grid_keys, gv)))
                    raw_cases.append((bi, ov, b.repeats, b.seeds, b.name))
    for _, _, oset in overrides:
        for k in oset:
            note(".".join(k))

    planned: list[_PlannedCase] = []
    errors: list[str] = []
    n_runs = 0
    case_index = 0  # of the cases left after exclude
    base_seed = base_scene.seed
    for _, ov, b_repeats, b_seeds, b_name in raw_cases:
        data = copy.deepcopy(base)
        for k, v in ov.items():
            set_path(data, k, v)

        def value_of(k: tuple[str, ...], d=data) -> Any:
            return get_path(d, k)

        if any(all(norm(value_of(k)) == norm(v) for k, v in x.items()) for x in excludes):
            continue
        repeats, seeds = b_repeats if b_repeats is not None else spec.repeats, b_seeds or spec.seeds
        for o, where, oset in overrides:
            if all(norm(value_of(k)) == norm(v) for k, v in where.items()):
                for k, v in oset.items():
                    set_path(data, k, v)
                if o.repeats is not None:
                    repeats, seeds = o.repeats, None
                if o.seeds is not None:
                    seeds = o.seeds
        params = {}
        for k in param_keys:
            v = value_of(tuple(k.split(".")))
            params[k] = v
        label = ", ".join(f"{k.rsplit('.', 1)[-1]}={fmt(v)}" for k, v in params.items() if v is not None)
        if b_name:
            label = f"{b_name}: {label}" if label else b_name
        label = label or "base"
        case_seed = data.get("seed", base_seed)
        if not isinstance(case_seed, int) or isinstance(case_seed, bool):
            errors.append(f"case {case_index} ({label}): seed: must be an integer (got {case_seed!r})")
            case_index += 1
            continue
        adaptive = repeats if isinstance(repeats, AdaptiveRepeats) else None
        if adaptive is not None and seeds:
            raise InputError(f"{source}: case {case_index} ({label}): adaptive repeats take the seeds seed, seed + 1, "
                             "…; give no 'seeds' for it (remove 'seeds' or give 'repeats' as a number)")
        n_runs += len(seeds) if seeds else _seed_count(repeats)
        _check_run_count(n_runs, source, "the cases with their repeats/seeds (after exclude and overrides)")
        planned.append(_PlannedCase(case_index, data, label, params, list(seeds) if seeds else
                                    [case_seed + k for k in range(_seed_count(repeats))], b_name, adaptive))
        case_index += 1

    runs: list[RunSpec] = []
    reserve: list[RunSpec] = []
    adaptive: dict[str, AdaptiveRepeats] = {}
    seen: dict[str, RunSpec] = {}
    duplicates = 0
    for case in planned:
        case_id = None
        for rep, seed in enumerate(case.seeds):
            d = copy.deepcopy(case.data)
            d["seed"] = seed
            d["name"] = f"{name}-c{case.index:04d}-r{rep}"[:64]
            src = f"{source}: case {case.index} ({case.label}; repeat {rep}, seed {seed})"
            try:
                scene = scene_from_dict(d, source=src)
            except InputError as e:
                errors.append(str(e).removeprefix(f"{source}: "))
                break
            rid = scene_hash(scene)
            if case_id is None:
                case_id = scene_hash(scene.model_copy(update={"seed": 1}))
            if rid in seen:
                duplicates += 1
                continue
            r = resolve(scene)
            spec_run = RunSpec(run_id=rid, case_id=case_id, case_index=case.index, repeat=rep, seed=seed,
                               label=case.label, params=case.params, scene=scene, ranks=spec.ranks_per_run,
                               sweep=case.sweep,
                               derived={"L_over_d": r.grains.aspect_ratio,
                                        "D_over_d_star": r.silo.D_over_d_star,
                                        "Dsilo_over_D": r.silo.Dsilo_over_D,
                                        "silo_diameter_m": r.silo.diameter_m,
                                        "orifice_diameter_m": r.silo.orifice_diameter_m,
                                        "n_grains": r.grains.count})
            seen[rid] = spec_run
            if case.adaptive is not None:
                adaptive[case_id] = case.adaptive
            (reserve if case.adaptive is not None and rep >= case.adaptive.min else runs).append(spec_run)
    if errors:
        head = "; ".join(errors[:5])
        more = f"; … and {len(errors) - 5} more invalid cases" if len(errors) > 5 else ""
        raise InputError(f"{source}: {len(errors)} invalid case{'s' if len(errors) > 1 else ''} (nothing was "
                         f"run): {head}{more}")
    if not runs:
        raise InputError(f"{source}: the campaign has no runs (everything excluded?)")
    return Campaign(name=name, path=path, runs=runs, param_keys=param_keys, spec=spec, duplicates=duplicates,
                    n_cases=case_index, adaptive=adaptive, reserve=reserve)
