"""silowf's matplotlib style (``silowf.mplstyle``, shipped in the package) and the figure formats.

Every figure silowf writes is drawn under :func:`style` and saved by :func:`save` in each of the formats
asked for (``--format png,pdf,svg``); the CSV beside a figure is written by its module.
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Iterator, Sequence

from .. import atomic
from ..errors import InputError

#: the style file
STYLE = Path(__file__).with_name("silowf.mplstyle")
#: formats a figure may be written in
FORMATS = ("png", "pdf", "svg")
#: smallest legend and axis-label sizes of the style [pt] (checked by the tests)
MIN_LEGEND_PT, MIN_LABEL_PT = 8.0, 9.0


def pyplot():
    """matplotlib.pyplot on the non-interactive Agg back end."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


@contextlib.contextmanager
def style() -> Iterator[None]:
    """Draw under silowf's style (restored afterwards)."""
    plt = pyplot()
    with plt.style.context(str(STYLE)):
        yield


def parse_formats(text: str | Sequence[str]) -> tuple[str, ...]:
    """``"png,pdf"`` → ('png', 'pdf'); InputError naming --format and the allowed ones otherwise."""
    items = [t.strip().lower() for t in (text.split(",") if isinstance(text, str) else text)]
    bad = [t for t in items if t not in FORMATS]
    if bad or not items:
        raise InputError(f"--format: {', '.join(bad) or repr(text)} not allowed (allowed: comma-separated "
                         f"{', '.join(FORMATS)})")
    return tuple(dict.fromkeys(items))


def save(fig, base: Path, formats: Sequence[str] = ("png",)) -> list[Path]:
    """Write ``fig`` as ``base.<format>`` for each format (atomically) and close it."""
    plt = pyplot()
    out = []
    try:
        base.parent.mkdir(parents=True, exist_ok=True)
        for fmt in formats:
            path = base.with_name(f"{base.name}.{fmt}")
            with atomic.atomic_path(path) as tmp:
                fig.savefig(tmp, format=fmt)
            out.append(path)
    finally:
        plt.close(fig)
    return out
