"""Hand-made LAMMPS/LIGGGHTS-style dumps for the tests of dumps silowf did not write."""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: The start of a LIGGGHTS deck written by a test (not by silowf's templates): SI units, a closed 26 × 26 × 47 mm
#: box, Hertz contacts with tangential history (E = 5 MPa, ν = 0.3, e = 0.3, μ = 0.4), dt = 1e-5 s, gravity along
#: −z; the test adds its walls, grains, computes and dumps.
LIGGGHTS_BOX_PREAMBLE = """atom_style granular
atom_modify map array
boundary f f f
newton off
communicate single vel yes
units si
region domain block -0.013 0.013 -0.013 0.013 -0.002 0.045 units box
create_box 1 domain
neighbor 0.0005 bin
neigh_modify delay 0
fix m1 all property/global youngsModulus peratomtype 5.e6
fix m2 all property/global poissonsRatio peratomtype 0.3
fix m3 all property/global coefficientRestitution peratomtypepair 1 0.3
fix m4 all property/global coefficientFriction peratomtypepair 1 0.4
pair_style gran model hertz tangential history
pair_coeff * *
timestep 1e-5
fix gravi all gravity 9.81 vector 0.0 0.0 -1.0
"""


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
