"""Engines that run silowf scenes, one package each: :mod:`.liggghts` (LIGGGHTS subprocess), :mod:`.lammps`
(the PyPI module in a child process), :mod:`.reference` (the in-house DEM library :mod:`silowf.reference`).

Each package's class implements :class:`.base.Engine`; :data:`silowf.engine_registry.ADAPTERS` is the one
place that names them.
Shared by the packages: :mod:`.silo_plan` (the engine-neutral numbers of a silo run), :mod:`.columns`
(dump column layouts), :mod:`.deck_env` (the Jinja environment of ``templates/``), :mod:`.collision` (the
collision measurement's result).
"""

from __future__ import annotations

import importlib
from pathlib import Path

from ..errors import EngineNotAvailable, InputError
from ..resolved import ResolvedRecord
from ..engine_registry import ADAPTERS, ENGINES
from ..scene import Scene
from .base import Engine


def get_engine(name: str) -> Engine:
    """The engine object for a scene's ``engine`` name."""
    if name not in ENGINES:
        raise InputError(f"--engine: {name!r} is not allowed; choose one of {', '.join(ENGINES)}")
    module, cls = ADAPTERS[name]
    try:
        adapter = getattr(importlib.import_module(module), cls)
    except ImportError as e:
        raise EngineNotAvailable(f"engine: {name!r} is not available ({e})") from None
    return adapter()


def render_inputs(scene: Scene, directory: str | Path, ranks: int = 1, overwrite: bool = False) -> ResolvedRecord:
    """``silowf render``: the scene's engine writes its input into a fresh, marked deck folder (LIGGGHTS:
    ``in.silo`` and meshes; LAMMPS: ``in.silo``, ``lammps_plan.json``, ``rod.mol``; the reference engine, which
    reads no deck: its resolved parameters; all: ``scene.resolved.json`` and ``dumps/``).

    The engine first checks that it can run the scene as asked (InputError, nothing written); the folder
    is claimed as :func:`silowf.rundir.claim` does (``overwrite`` replaces only a folder silowf marked).
    Returns the resolved scene (``scene.resolved.json``).
    """
    from ..rundir import RunKind, claim
    from ..runner import check_engine
    from ..scene import scene_hash

    eng = check_engine(scene, scene.engine, ranks)
    claim(directory, RunKind.DECK, scene_hash(scene), overwrite)
    return eng.prepare(scene, Path(directory), ranks)
