"""Where silowf's data files live: deck templates, LIGGGHTS patches, example scenes and campaigns.

The one module that owns those paths. A source checkout (editable install) uses the tree's own
``templates/``, ``scripts/liggghts-patches/`` and ``campaigns/``; an installed wheel carries copies inside
the package (``silowf/templates`` from the CMake install, ``silowf/_data/...`` from ``wheel.force-include``
in pyproject.toml), found through :mod:`importlib.resources`.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

#: The source tree's root, when this package is imported from a checkout (else unused).
SOURCE_ROOT = Path(__file__).resolve().parent.parent


def _installed(*parts: str) -> Path | None:
    """``silowf/<parts>`` of the installed package, as a real directory (None if absent)."""
    node = resources.files("silowf").joinpath(*parts)
    if isinstance(node, Path) and node.is_dir():
        return node
    return None


def _find(what: str, source: Path, installed: tuple[str, ...], probe: str) -> Path:
    """The source tree's directory, else the installed copy; each must contain ``probe``."""
    inst = _installed(*installed)
    for cand in (source, inst):
        if cand is not None and (cand / probe).exists():
            return cand
    raise FileNotFoundError(f"silowf {what} not found (looked in {source} and the installed package's "
                            f"{'/'.join(('silowf',) + installed)}; expected {probe} inside)")


def templates_dir() -> Path:
    """The Jinja deck templates (``templates/liggghts``, ``templates/lammps``)."""
    return _find("deck templates", SOURCE_ROOT / "templates", ("templates",), "liggghts/deck.in.j2")


def patches_dir() -> Path:
    """The LIGGGHTS source patches (``scripts/liggghts-patches/*.patch``)."""
    return _find("LIGGGHTS patches", SOURCE_ROOT / "scripts" / "liggghts-patches",
                 ("_data", "liggghts-patches"), "0001-gcc12-int-to-string.patch")


def examples_dir() -> Path:
    """The example campaigns (``*.yaml``) with their scenes (``scenes/*.yaml``)."""
    return _find("example scenes and campaigns", SOURCE_ROOT / "campaigns", ("_data", "examples"),
                 "scenes/ci-spheres.yaml")


def example_files() -> list[Path]:
    """Paths, relative to :func:`examples_dir`, of every example file (campaigns, then scenes)."""
    root = examples_dir()
    return ([p.relative_to(root) for p in sorted(root.glob("*.yaml"))]
            + [p.relative_to(root) for p in sorted((root / "scenes").glob("*.yaml"))])
