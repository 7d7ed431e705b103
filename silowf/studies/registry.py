"""The one list of studies a campaign file may name (``study: <name>``); a new study is added here."""

from __future__ import annotations

from ..errors import InputError
from . import Study
from .silo_discharge import STUDY as SILO_DISCHARGE

#: the study of a campaign file without ``study:`` (every campaign before studies had names)
DEFAULT_STUDY = SILO_DISCHARGE.name
STUDIES: dict[str, Study] = {s.name: s for s in (SILO_DISCHARGE,)}


def get_study(name: str | None) -> Study:
    """The study called ``name`` (None: :data:`DEFAULT_STUDY`); InputError (exit 2) naming ``study`` if unknown."""
    key = DEFAULT_STUDY if name is None else name
    if key not in STUDIES:
        raise InputError(f"study: {key!r} is not a known study (known: {', '.join(STUDIES)})")
    return STUDIES[key]
