"""Studies: what a campaign report makes beyond its generic products, one package per study.

The generic report (:func:`silowf.campaign.write_report`) writes ``summary.csv``, the flow-rate figures of
:mod:`silowf.campaign.figures` and the project-wide trend test :mod:`silowf.campaign.trend` (``trend.csv``)
for every campaign, then asks the campaign's study (the campaign file's ``study:``, default
:data:`silowf.studies.registry.DEFAULT_STUDY`) for its products. A study is a :class:`Study`: a name and one
function from a :class:`ReportInput` to the files it wrote. Each study is a package under ``silowf/studies/``
exposing ``STUDY``; :mod:`silowf.studies.registry` is the one place that lists them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable

if TYPE_CHECKING:
    import pandas as pd

    from ..campaign.spec import Campaign
    from ..campaign.store import Store


@dataclass(frozen=True)
class ReportInput:
    """What a study's report products are made from."""

    campaign: Campaign
    store: Store
    #: the campaign's summary table (``summary.csv``: one row per run, ``silowf.campaign.summary``)
    table: pd.DataFrame
    #: the folder the products go to (``OUT_ROOT/figures`` or ``--figures``)
    out_dir: Path
    #: figure formats asked for (``png``, ``pdf``, ``svg``); every figure also writes the CSV it plots
    formats: tuple[str, ...]


@dataclass(frozen=True)
class Study:
    """A study: its name (the campaign file's ``study:`` value), one line on what it reports, and the function
    that writes its report products (figures and tables, under ``ReportInput.out_dir`` only) and returns
    their paths."""

    name: str
    summary: str
    products: Callable[[ReportInput], list[Path]]
