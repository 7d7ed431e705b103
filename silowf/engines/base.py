"""The engine interface the runner drives. Every engine writes the same run-directory files:

- ``dumps/timeseries.txt``: ``# time_s discharged_mass_kg discharged_count basal_force_N n_atoms ke_J``
- ``dumps/grains.dump`` (+ ``dumps/bodies.dump`` for rods), ``dumps/contacts.dump``,
  ``dumps/wall_contacts.dump`` in LAMMPS text-dump format, columns named in ``dumps/columns.json``
- screen lines ``SILOWF_PHASE <fill|settle|open|discharge>``, ``SILOWF_SETTLED time=…``,
  ``SILOWF_STOPPED time=…`` (no grain left for ``clog_time``), ``SILOWF_DONE time=… atoms=… discharged=…`` and thermo rows
  ``step time atoms ke discharged_mass`` (see :mod:`silowf.progress`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Protocol

from ..process import ProcessResult
from ..resolved import ResolvedRecord
from ..scene import Scene


class Engine(Protocol):
    """One simulation engine (LIGGGHTS, LAMMPS, the reference step)."""

    name: str

    def check(self, scene: Scene, ranks: int) -> None:
        """Raise InputError / EngineNotAvailable if this engine cannot run the scene as asked."""

    def version(self, scene: Scene | None = None) -> str:
        """Engine version string for summary.json; with ``scene``, including any scene option that selects
        the engine's physics (the reference engine's contact-model revision)."""

    def prepare(self, scene: Scene, run_dir: Path, ranks: int) -> ResolvedRecord:
        """Write the input (deck, meshes, scene.resolved.json, dumps/columns.json; names of
        :mod:`silowf.rundir`) into a folder already claimed; return the record written. ``silowf render`` calls it
        alone, after :meth:`check`."""

    def execute(self, run_dir: Path, ranks: int, on_line: Callable[[str], None],
                wall_time_limit_s: float | None, hang_timeout_s: float | None) -> ProcessResult:
        """Run the prepared input in ``run_dir``, feeding every screen line to ``on_line``."""
