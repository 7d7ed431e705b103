"""The study's points (one setting varied at a time) and the campaigns that run them."""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from .config import FORCE_RUN, StudyConfig

@dataclass
class Point:
    """One measured point of the map: an axis value, its scene overrides, seeds, ranks."""

    axis: str
    value: Any
    overrides: dict[str, Any]
    repeats: int
    group: str = "L3"           # which base scene (L3, L6)
    ranks: int = 1
    kind: str = "run"           # run | force | cg | truth
    cg: tuple[float, str] | None = None
    run_ids: list[str] = field(default_factory=list)

    @property
    def label(self) -> str:
        v = self.value
        if self.axis == "cg" and self.cg:
            return f"cg: w=L/{1 / self.cg[0]:g}, {self.cg[1]}"
        if isinstance(v, float):
            v = f"{v:g}"
        return f"{self.axis}: {v}"


def base_for(cfg: StudyConfig, group: str) -> dict[str, Any]:
    """The base scene (a mapping) of a group of points: L3 the study's base, L6 with its aspect overrides."""
    from ..campaign.keys import set_path  # same dotted-key semantics as campaigns

    base = copy.deepcopy(cfg.base)
    if group == "L6":
        for k, v in cfg.aspect_base.items():
            set_path(base, tuple(k.split(".")), v)
    return base


def build_points(cfg: StudyConfig, axes: Sequence[str]) -> list[Point]:
    pts = [Point("truth", "truth", dict(cfg.truth), cfg.repeats, kind="truth"),
           Point("base", "base", {}, cfg.repeats)]
    for axis in axes:
        if axis == "cg":
            for w, k in cfg.cg:
                pts.append(Point("cg", f"L/{1 / w:g} {k}", {}, cfg.repeats, kind="cg", cg=(w, k)))
            continue
        if axis == "aspect":
            if not cfg.aspect_points:
                continue
            reps = max(2, cfg.repeats - 1)
            pts.append(Point("aspect", "truth", dict(cfg.truth), reps, group="L6", kind="truth"))
            for v, ov in cfg.aspect_points:
                pts.append(Point("aspect", v, ov, reps, group="L6"))
            continue
        if axis == "resolution":
            for v, ov in cfg.force_points:
                pts.append(Point("force", v, {**ov, **FORCE_RUN}, 1 if cfg.name == "quick" else cfg.repeats,
                                 kind="force"))
        for v, ov in cfg.axes.get(axis, []):
            reps = 1 if axis in ("output", "ranks") else cfg.repeats
            pts.append(Point(axis, v, ov, reps, ranks=2 if axis == "ranks" else 1))
    return pts


def _campaign_dict(name: str, base: dict, blocks: list[dict], ranks: int, cfg: StudyConfig) -> dict:
    return {"name": name, "base": base, "sweeps": blocks, "ranks_per_run": ranks,
            "executor": {"kind": "local", "wall_time_limit_s": cfg.wall_time_limit_s, "hang_timeout_s": 300}}


def split_point(cfg: StudyConfig, p: Point) -> tuple[str, dict[str, Any], dict[str, Any]]:
    """(campaign name, base scene, case overrides) of a point. The engine goes into the campaign's base
    (a swept ``engine`` key would collide with the summary's ``engine`` column): one campaign per base
    scene × engine × ranks."""
    base = base_for(cfg, p.group)
    ov = dict(p.overrides)
    eng = ov.pop("engine", base["engine"])
    if eng != base["engine"]:
        base["engine"] = eng
        if "grains.representation" in ov:
            base["grains"]["representation"] = ov.pop("grains.representation")
    ranks = 1 if p.kind == "cg" else p.ranks
    return f"acc-{cfg.name}-{p.group}-{eng}-np{ranks}", base, ov


def campaigns(cfg: StudyConfig, points: list[Point]):
    """The study's campaigns, with each point's run ids filled in."""
    from ..campaign import campaign_from_dict

    groups: dict[str, tuple[dict, int, list[dict]]] = {}
    for p in points:
        if p.kind == "cg":
            continue
        name, base, ov = split_point(cfg, p)
        block = {"name": f"p{len(groups.get(name, ({}, 0, []))[2])}", "cases": [ov] if ov else [{}],
                 "repeats": p.repeats}
        one = campaign_from_dict(_campaign_dict(name, base, [block], p.ranks, cfg), source=f"{name}: {p.label}")
        p.run_ids = [r.run_id for r in one.runs]
        groups.setdefault(name, (base, p.ranks, []))[2].append(block)
    out = [(name, campaign_from_dict(_campaign_dict(name, base, blocks, ranks, cfg), source=name))
           for name, (base, ranks, blocks) in groups.items()]
    base_pt = next(p for p in points if p.axis == "base")
    for p in points:
        if p.kind == "cg":
            p.run_ids = list(base_pt.run_ids)
    return out


def run_dir_of(out: Path, cfg: StudyConfig, p: Point, rid: str) -> Path:
    """The run directory of run ``rid`` of point ``p`` under the study's output folder ``out``."""
    return out / "campaigns" / split_point(cfg, p)[0] / "runs" / rid
