"""Helpers to write synthetic LAMMPS/LIGGGHTS dumps (imported by name: a conftest is not a module to import)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parents[1] / "data" / "liggghts"


def dump_text(frames, names, *, kind="atoms", trailing=True, crlf=False, fmt="%.17g",
              box=((-1.0, 1.0), (-1.0, 1.0), (0.0, 2.0))) -> bytes:
    """``frames``: list of (step, 2-D array with len(names) columns)."""
    item = "ATOMS" if kind == "atoms" else "ENTRIES"
    out = []
    for step, arr in frames:
        arr = np.asarray(arr, dtype=float).reshape(-1, len(names))
        out.append("ITEM: TIMESTEP\n%d\n" % step)
        out.append(f"ITEM: NUMBER OF {item}\n{arr.shape[0]}\n")
        out.append("ITEM: BOX BOUNDS ff ff ff\n")
        for lo, hi in box:
            out.append(f"{lo:g} {hi:g}\n")
        out.append(f"ITEM: {item} " + " ".join(names) + (" \n" if trailing else "\n"))
        for row in arr:
            vals = [("%d" % v) if (n in ("id", "mol", "type", "id_i", "id_j", "body_i", "body_j")
                                   and float(v).is_integer()) else (fmt % v)
                    for n, v in zip(names, row)]
            out.append(" ".join(vals) + (" \n" if trailing else "\n"))
    text = "".join(out)
    if crlf:
        text = text.replace("\n", "\r\n")
    return text.encode()


ATOM_NAMES = ["id", "type", "x", "y", "z", "vx", "vy", "vz", "omegax", "omegay", "omegaz",
              "radius", "mass"]


def sphere_frames(n=20, nframes=4, seed=0, leave=0):
    """Synthetic sphere frames; ``leave`` grains (highest ids first) leave per frame."""
    rng = np.random.default_rng(seed)
    frames = []
    for f in range(nframes):
        m = n - leave * f
        ids = np.arange(1, m + 1)
        rng.shuffle(ids)
        arr = np.column_stack([
            ids, np.ones(m), rng.uniform(-0.5, 0.5, (m, 3)), rng.normal(size=(m, 3)),
            rng.normal(size=(m, 3)), np.full(m, 0.0012), np.full(m, 8.1e-6),
        ])
        frames.append((1000 + 100 * f, arr))
    return frames
