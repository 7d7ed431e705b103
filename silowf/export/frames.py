"""``--frames``: which frames of a trajectory to export (indices = rows of ``/frames``, 0-based)."""

from __future__ import annotations

from silowf.errors import InputError

_ALLOWED = "allowed: START:STOP[:STEP] (Python slice, STEP > 0) or comma-separated frame indices, e.g. 0:10:2 or 0,5,9"


def select_frames(spec: str | None, n_frames: int) -> list[int]:
    """The frame indices ``spec`` selects from a trajectory of ``n_frames`` frames, increasing; all frames for
    None. Negative indices count from the end. InputError naming ``--frames`` if ``spec`` is malformed, selects
    nothing, repeats a frame or names one outside 0 … n_frames − 1."""
    if spec is None:
        return list(range(n_frames))
    text = spec.strip()
    try:
        if ":" in text:
            parts = [int(p) if p.strip() else None for p in text.split(":")]
            if len(parts) > 3 or (len(parts) == 3 and parts[2] is not None and parts[2] <= 0):
                raise ValueError
            picked = list(range(n_frames))[slice(*parts)]
        else:
            picked = [int(p) for p in text.split(",")]
    except ValueError:
        raise InputError(f"--frames {spec!r}: {_ALLOWED}") from None
    bad = [k for k in picked if not -n_frames <= k < n_frames]
    if bad:
        raise InputError(f"--frames {spec!r}: frame {bad[0]} does not exist (the trajectory has {n_frames} frames, "
                         f"0 to {n_frames - 1})")
    picked = [k % n_frames for k in picked]
    if not picked:
        raise InputError(f"--frames {spec!r}: selects no frame of the {n_frames}; {_ALLOWED}")
    if len(set(picked)) != len(picked):
        raise InputError(f"--frames {spec!r}: names a frame twice; {_ALLOWED}")
    return sorted(picked)
