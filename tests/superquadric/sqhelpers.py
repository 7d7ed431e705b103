"""Helpers shared by the superquadric tests (no __init__.py: imported through conftest's sys.path)."""

from __future__ import annotations

from pathlib import Path

from silowf.scene import load_scene, scene_from_dict

ROOT = Path(__file__).resolve().parents[2]


def superquadric_scene(name: str = "ci-rods", **grains):
    """A shipped scene with its rods switched to superquadrics (grain keys overridable)."""
    data = load_scene(ROOT / "campaigns" / "scenes" / f"{name}.yaml").model_dump(mode="json")
    data["grains"]["representation"] = "superquadric"
    data["grains"].update(grains)
    return scene_from_dict(data)
