"""The one folder silowf caches in (engine builds, the per-host throughput table): ``$SILOWF_CACHE_DIR``,
else ``$XDG_CACHE_HOME/silowf``, else ``~/.cache/silowf``. Only silowf writes below it."""

from __future__ import annotations

import os
from pathlib import Path

CACHE_ENV = "SILOWF_CACHE_DIR"


def cache_root() -> Path:
    """The cache folder (not created here)."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV]).expanduser()
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "silowf"
