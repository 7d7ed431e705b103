"""``engine: reference``: the adapter between the runner (:class:`silowf.engines.base.Engine`) and the in-house
DEM library :mod:`silowf.reference` (true spherocylinders, C++ step).

Rods are always exact spherocylinders here (whatever ``representation`` says), so the resolved
scene records ``representation: exact`` and one "atom" per grain. The simulation runs in a child
process (:mod:`silowf.engines.reference.child`) so that wall-time, hang and signal handling are the same as
for LIGGGHTS.

The contact-model revision of a run (:class:`~silowf.reference.ContactModel`) is the latest,
``MODEL_REVISION``, unless the scene's ``contact.model_revision`` names another (``2`` reproduces runs made
before revision 3; a scene that names none keeps its identity). It is written into ``scene.resolved.json`` (``deck.contact_model``,
which the child reads) and into the run's ``engine_version``.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from ... import atomic
from ...errors import InputError
from ...process import run_streaming
from ...reference.params import MODEL_REVISION, ContactModel, RefParams, SiloGeometry
from ...resolved import ResolvedRecord
from ...rundir import DUMP_DIR, ENGINE_LOG, RESOLVED_NAME
from ...scene import Scene, resolve
from ..silo_plan import counter_height, resolved_record

__all__ = ["ReferenceAdapter", "contact_model", "run_parameters"]
CHILD_MODULE = "silowf.engines.reference.child"


def contact_model(scene: Scene | None) -> ContactModel:
    """The contact-model revision a run of ``scene`` uses: its ``contact.model_revision``, else MODEL_REVISION
    (InputError naming the key for a revision this engine does not have)."""
    chosen = scene.contact.model_revision if scene is not None else None
    if chosen is None:
        return MODEL_REVISION
    try:
        return ContactModel(chosen)
    except ValueError:
        known = ", ".join(f"{int(m)} ({m.name})" for m in ContactModel)
        raise InputError(f"contact.model_revision: the reference engine's contact models are {known} "
                         f"(got {chosen})") from None


def run_parameters(scene: Scene) -> tuple[RefParams, SiloGeometry]:
    """The engine parameters and silo geometry (SI) that a run of ``scene`` uses, as its child reads them from
    ``scene.resolved.json`` (one thread; the thread count changes no result)."""
    from .child import params_from_resolved
    return params_from_resolved(ReferenceAdapter()._resolved(scene, 1))


class ReferenceAdapter:
    """silowf's own C++ DEM for true spherocylinders (:class:`silowf.reference.ReferenceEngine`), threads
    instead of MPI ranks (implements :class:`silowf.engines.base.Engine`)."""

    name = "reference"

    def check(self, scene: Scene, ranks: int) -> None:
        from ...reference.engine import ReferenceEngine
        if ranks > (os.cpu_count() or 1) * 2:
            raise InputError(f"--np: the reference engine uses threads; at most {(os.cpu_count() or 1) * 2}")
        p, _ = run_parameters(scene)
        try:
            ReferenceEngine.check_dt(p)
        except ValueError as e:
            raise InputError(f"time.dt_fraction: {e}") from None

    def version(self, scene: Scene | None = None) -> str:
        from ... import __version__
        return f"silowf-reference {__version__} (contact model {int(contact_model(scene))})"

    def _resolved(self, scene: Scene, ranks: int) -> ResolvedRecord:
        r = resolve(scene)
        g = r.grains
        return resolved_record(
            scene, {"dt_s": r.time.dt_s, "counter_z_m": counter_height(g.length_m, r.silo.orifice_diameter_m / 2),
                    "threads": ranks, "contact_model": int(contact_model(scene))},
            representation="exact" if g.shape == "rod" else "sphere", atoms_per_grain=1)

    def prepare(self, scene: Scene, run_dir: Path, ranks: int) -> ResolvedRecord:
        res = self._resolved(scene, ranks)
        (run_dir / DUMP_DIR).mkdir(parents=True, exist_ok=True)
        atomic.write_text(run_dir / RESOLVED_NAME, json.dumps(res.to_json_dict(), indent=1) + "\n")
        return res

    def execute(self, run_dir: Path, ranks: int, on_line, wall_time_limit_s, hang_timeout_s):
        argv = [sys.executable, "-u", "-m", CHILD_MODULE, str(run_dir.resolve()), str(ranks)]
        env = dict(os.environ, OMP_NUM_THREADS=str(ranks))
        return run_streaming(argv, cwd=run_dir, log_path=run_dir / ENGINE_LOG, on_line=on_line,
                             wall_time_limit_s=wall_time_limit_s, hang_timeout_s=hang_timeout_s, env=env)
