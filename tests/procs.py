"""Process look-ups of the fault tests (imported by name)."""

from __future__ import annotations

import os
from pathlib import Path


def engine_pids(run_dir: Path) -> list[int]:
    """Processes whose working directory is ``run_dir`` (the engine and its launcher)."""
    pids = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                if Path(os.readlink(p / "cwd")) == run_dir.resolve():
                    pids.append(int(p.name))
            except OSError:
                pass
    return pids
