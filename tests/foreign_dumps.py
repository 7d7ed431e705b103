"""Hand-made LAMMPS/LIGGGHTS-style dumps for the tests of dumps silowf did not write."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def lattice(n: int, a: float, z0: float = 0.0) -> np.ndarray:
    """Simple cubic lattice of n³ sites, spacing a [m], lowest corner at (0, 0, z0)."""
    g = (np.arange(n) + 0.5) * a
    x, y, z = np.meshgrid(g, g, g + z0, indexing="ij")
    return np.column_stack([x.ravel(), y.ravel(), z.ravel()])


def write_dump(path: Path, frames, names, box, units: str | None = None, times=None, trailing: bool = False):
    """``frames``: list of (step, dict name -> column); ``box``: (3, 2) bounds."""
    with open(path, "w") as f:
        for k, (step, cols) in enumerate(frames):
            n = len(next(iter(cols.values())))
            if units is not None:
                f.write(f"ITEM: UNITS\n{units}\n")
            if times is not None:
                f.write(f"ITEM: TIME\n{times[k]!r}\n")
            f.write(f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS pp pp pp\n")
            for lo, hi in box:
                f.write(f"{float(lo)!r} {float(hi)!r}\n")
            f.write("ITEM: ATOMS " + " ".join(names) + "\n")
            for r in range(n):
                f.write(" ".join(repr(float(cols[c][r])) if c not in ("id", "type", "mol") else str(int(cols[c][r]))
                                 for c in names) + (" \n" if trailing else "\n"))
    return path


def write_local(path: Path, frames, ncol: int):
    """A ``dump local`` with ``c_pairs[k]`` headers; ``frames``: list of (step, (m, ncol) rows)."""
    with open(path, "w") as f:
        for step, rows in frames:
            f.write(f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ENTRIES\n{len(rows)}\n"
                    "ITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\nITEM: ENTRIES "
                    + " ".join(f"c_pairs[{k + 1}]" for k in range(ncol)) + " \n")
            for r in rows:
                f.write(" ".join(repr(float(v)) for v in r) + " \n")
    return path
