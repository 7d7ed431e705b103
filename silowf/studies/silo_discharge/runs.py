"""What the study reads of a run directory beside the summary table: its resolved scene."""

from __future__ import annotations

import json

from ...campaign.store import Store
from ...rundir import RESOLVED_NAME


def resolved(store: Store, run_id: str) -> dict | None:
    """The run's ``scene.resolved.json`` (SI values), None when it is missing or unreadable."""
    try:
        return json.loads((store.run_dir(run_id) / RESOLVED_NAME).read_text())
    except (OSError, ValueError):
        return None
