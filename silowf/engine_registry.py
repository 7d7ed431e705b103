"""The engines a scene may name, and the adapter class of each: the one place a new engine is registered.

A new engine is a package ``silowf/engines/<name>/`` whose class implements :class:`silowf.engines.base.Engine`,
plus one line here. This module imports nothing, so that the scene model (the allowed ``engine:`` values) and the
engine layer (:func:`silowf.engines.get_engine`) both read it without importing each other.
"""

#: engine name → (module, class) of its adapter, in the order the scene's ``engine:`` key lists them
ADAPTERS: dict[str, tuple[str, str]] = {
    "liggghts": ("silowf.engines.liggghts", "LiggghtsAdapter"),
    "lammps": ("silowf.engines.lammps", "LammpsAdapter"),
    "reference": ("silowf.engines.reference", "ReferenceAdapter"),
}
#: the allowed values of a scene's ``engine:``
ENGINES: tuple[str, ...] = tuple(ADAPTERS)
