"""What the study reads of a run directory beside the summary table: its resolved scene."""

from __future__ import annotations

from ...campaign.store import Store
from ...errors import InputError
from ...resolved import ResolvedRecord, load_resolved
from ...rundir import RESOLVED_NAME


def resolved(store: Store, run_id: str) -> ResolvedRecord | None:
    """The run's ``scene.resolved.json`` (SI values), None when it is missing or unreadable."""
    try:
        return load_resolved(store.run_dir(run_id) / RESOLVED_NAME)
    except InputError:
        return None
