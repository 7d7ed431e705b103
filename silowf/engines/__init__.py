"""Engines that run silowf scenes: LIGGGHTS (subprocess), the reference spherocylinder step, LAMMPS."""

from __future__ import annotations

from ..errors import EngineNotAvailable, InputError
from ..scene import ENGINES
from .base import Engine


def get_engine(name: str) -> Engine:
    """The engine object for a scene's ``engine`` name."""
    if name not in ENGINES:
        raise InputError(f"--engine: {name!r} is not allowed; choose one of {', '.join(ENGINES)}")
    if name == "liggghts":
        from .liggghts import LiggghtsEngine
        return LiggghtsEngine()
    if name == "reference":
        try:
            from ..reference.backend import ReferenceEngineBackend
        except ImportError as e:
            raise EngineNotAvailable(f"engine: 'reference' is not available ({e})") from None
        return ReferenceEngineBackend()
    try:
        from .lammps import LammpsEngine
    except ImportError as e:
        raise EngineNotAvailable(f"engine: 'lammps' is not available ({e})") from None
    return LammpsEngine()
