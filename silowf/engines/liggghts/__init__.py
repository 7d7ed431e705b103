"""The LIGGGHTS engine: LIGGGHTS-PUBLIC as a subprocess (serial or MPI) on a rendered deck.

Modules: :mod:`.runtime` (the binary, the registered superquadric build, ``liggghts -h`` styles, the MPI
launcher, the command line), :mod:`.deck` (scene → ``in.silo`` from ``templates/liggghts/``),
:mod:`.geometry` (the base-plate, plug and counter meshes), :mod:`.superquadric` (the rod → superquadric
mapping), :mod:`.collision` (the head-on collision measurement), :mod:`.build` (``silowf engines
build-liggghts --superquadric``); this package holds the engine class.
"""

from __future__ import annotations

from pathlib import Path

from ...process import run_streaming
from ...resolved import ResolvedRecord
from ...rundir import DECK_NAME, ENGINE_LOG
from .deck import render_deck
from .runtime import check_scene_supported, command, find_binary, info

__all__ = ["LiggghtsAdapter"]


class LiggghtsAdapter:
    """LIGGGHTS-PUBLIC as a subprocess (serial or MPI) on a rendered deck (implements
    :class:`silowf.engines.base.Engine`)."""

    name = "liggghts"

    def __init__(self) -> None:
        self.binary: str | None = None  # chosen by check(): the superquadric build for superquadric rods

    def check(self, scene, ranks: int) -> None:
        rep = scene.grains.representation if scene.grains.shape == "rod" else None
        self.binary = find_binary(rep)
        check_scene_supported(scene.grains.shape, scene.grains.representation, self.binary)
        if ranks > 1:
            command(Path(DECK_NAME), ranks, self.binary)  # raises if no MPI launcher

    def version(self, scene=None) -> str:
        return info(self.binary).version

    def prepare(self, scene, run_dir: Path, ranks: int) -> ResolvedRecord:
        return render_deck(scene, run_dir, ranks=ranks).resolved

    def execute(self, run_dir: Path, ranks: int, on_line, wall_time_limit_s, hang_timeout_s):
        return run_streaming(command(run_dir / DECK_NAME, ranks, self.binary), cwd=run_dir,
                             log_path=run_dir / ENGINE_LOG, on_line=on_line, wall_time_limit_s=wall_time_limit_s,
                             hang_timeout_s=hang_timeout_s)
