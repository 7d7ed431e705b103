"""``silowf bench accuracy``: a measured accuracy–cost map of the simulation settings.

Around a fixed small rod scene (a scaled narrow silo, orifice in the increasing-flow-rate range), one
setting is varied at a time (*axes*):

* ``resolution``: multisphere n = 2, 3, 5, 9, 17 spheres per rod (tip-to-tip length kept; LIGGGHTS) and
  the exact spherocylinder (reference engine); superquadric only where the LIGGGHTS build has it;
* ``dt``: dt = t_c/16 … t_c/100 (t_c/10 is refused by the scene model for rods: tip contacts are shorter);
* ``stiffness``: kn/(m_p g/d) = 1e3 … 2e5 (the paper's);
* ``cg``: coarse-graining width w = L/8 … L/2 and kernel (post-processing of the base runs);
* ``output``: what is dumped (``measure``) and how often (``time.dump_interval``);
* ``ranks``: the base on 2 MPI ranks (LIGGGHTS) and the exact engine on 2 threads;
* ``aspect``: the resolution axis again for L/d = 6.1 (default study only).

Every point is a campaign case (:mod:`silowf.campaign`: resumable, one run directory per seed), repeated
with different seeds. Errors are measured against the *truth*, the most accurate affordable setting
(exact spherocylinders, paper stiffness 2e5, dt = t_c/100), as relative differences of the seed means
with the standard error of that difference; a difference below 2 standard errors is reported as
"within noise", not as a trend. Costs are CPU and wall seconds from each run's ``summary.json``, per
simulated second and per grain-step, the engine child's peak RSS and the output bytes.

Writes ``OUT/accuracy_runs.csv`` (one row per run), ``OUT/accuracy_table.csv`` and ``.md`` (one row per
point), ``OUT/energy_drift.csv``, ``OUT/pareto.png`` and ``OUT/recommendation.txt``; see ``docs/accuracy.md``.

Modules, one job each: :mod:`.config` (the study's definition), :mod:`.points` (points → campaigns),
:mod:`.running` (running them, the cost estimate), :mod:`.measure` (one run's values and cost),
:mod:`.drift` (energy drift), :mod:`.table` (per-run and per-point tables), :mod:`.report` (the table
files), :mod:`.pareto` (the figure), :mod:`.recommend` (the recommendation), :mod:`.workflow` (all of it: :func:`study`),
:mod:`.cli` (the command).
"""

from __future__ import annotations

from .cli import main, register
from .workflow import study

__all__ = ["main", "register", "study"]
