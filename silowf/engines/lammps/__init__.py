"""The LAMMPS engine: the same scenes and the same run directory as LIGGGHTS, through the PyPI ``lammps``
module (``pip install lammps mpich``; see ``docs/lammps.md``).

* **MPI runtime.** The wheel's ``liblammps.so`` needs ``libmpi.so.12``, which the PyPI ``mpich`` wheel
  installs under the environment's ``lib/``. Setting ``LD_LIBRARY_PATH`` from Python is too late, so
  :func:`.runtime.load_mpi_runtime` loads that library with ``RTLD_GLOBAL`` before ``lammps`` is
  imported; users never set anything.
* **Child process.** Each simulation runs in a child Python process (:mod:`silowf.engines.lammps.child`):
  an error inside a LAMMPS wall fix can abort the whole process (``terminate called …``), and a child
  gives the runner the same streamed output, wall-time/hang limits and clean kills as for LIGGGHTS.
* **Input.** :func:`.deck.render_input` writes ``in.silo`` (LAMMPS commands in ``# @block`` sections,
  from ``templates/lammps/``), ``rod.mol`` for rods, ``lammps_plan.json`` (the numbers the child's phase loop
  needs), ``scene.resolved.json`` and ``dumps/columns.json``. Only numbers reach the input.
* **Output.** LAMMPS writes ``dumps/timeseries.txt`` and ``dumps/grains.dump`` itself; contacts, wall
  contacts and rod bodies are written raw (``raw/``) and converted by :func:`.raw_dumps.convert_raw_dumps` into
  the LIGGGHTS column layout of ``dumps/columns.json`` when the child has finished.

:func:`lammps_info` (used by ``silowf doctor``) reports the LAMMPS version and installed packages.

Modules: :mod:`.runtime` (MPI runtime, the ``lammps`` module, ``lammps_info``, the child's command),
:mod:`.deck` (input rendering), :mod:`.child` (the child process), :mod:`.raw_dumps` (raw-dump
conversion), :mod:`.collision` (the collision measurement); this package holds the engine class; the numbers every engine
shares come from :mod:`silowf.engines.silo_plan`.
"""

from __future__ import annotations

from pathlib import Path

from ...errors import EngineNotAvailable, InputError
from ...resolved import ResolvedRecord
from ...rundir import ENGINE_LOG, LAMMPS_RAW_DIR
from .deck import render_input
from .raw_dumps import convert_raw_dumps
from .runtime import child_command, child_env, lammps_info

__all__ = ["LammpsAdapter", "lammps_info"]


class LammpsAdapter:
    """LAMMPS (PyPI ``lammps`` module) in a child process on a rendered input (implements
    :class:`silowf.engines.base.Engine`)."""

    name = "lammps"

    def check(self, scene, ranks: int) -> None:
        inf = lammps_info()
        if inf.missing_packages or inf.missing_styles:
            raise EngineNotAvailable(f"engine: this LAMMPS ({inf.version}) lacks "
                                     f"{', '.join(inf.missing_packages + inf.missing_styles)}")
        if scene.grains.shape == "rod" and scene.grains.representation != "multisphere":
            raise InputError(f"grains.representation: the LAMMPS engine runs rods as 'multisphere' rigid bodies "
                             f"(got {scene.grains.representation!r}; atom_style body cannot carry the paper's "
                             "contact model, see docs/lammps.md)")
        if ranks > 1:
            child_command(Path("."), ranks)  # raises if no mpiexec

    def version(self, scene=None) -> str:
        return lammps_info().version

    def prepare(self, scene, run_dir: Path, ranks: int) -> ResolvedRecord:
        return render_input(scene, run_dir, ranks=ranks)

    def execute(self, run_dir: Path, ranks: int, on_line, wall_time_limit_s, hang_timeout_s):
        from ...process import run_streaming
        result = run_streaming(child_command(run_dir.resolve(), ranks), cwd=run_dir,
                               log_path=run_dir / ENGINE_LOG, on_line=on_line,
                               wall_time_limit_s=wall_time_limit_s, hang_timeout_s=hang_timeout_s,
                               env=child_env())
        if (run_dir / LAMMPS_RAW_DIR).is_dir():
            try:
                convert_raw_dumps(run_dir)
            except Exception as e:  # noqa: BLE001 - a failed run's partial dumps may be unreadable
                if result.returncode == 0 and result.reason == "exited":
                    from ...errors import EngineError
                    raise EngineError(f"lammps: converting the raw dumps of {run_dir} failed: {e}") from e
        return result
