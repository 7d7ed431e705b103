"""Triangle meshes (ASCII STL) for the silo parts that LIGGGHTS treats as mesh walls. Lengths in metres.

The base plate is an annulus z = 0 between the orifice radius and beyond the silo wall; the plug is a
disk covering the orifice; the counter disk sits below the orifice and only counts discharged grains.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...rundir import MESH_FILES


def ring_segments(radius: float, max_chord: float) -> int:
    """Number of polygon segments so that no chord exceeds ``max_chord`` (at least 24)."""
    return max(24, int(math.ceil(2 * math.pi * radius / max_chord)))


def annulus_triangles(r_in: float, r_out: float, z: float, n: int) -> np.ndarray:
    """Triangles (T, 3, 3) of a flat annulus at height z, normals +z. r_in = 0 gives a disk."""
    a = np.linspace(0.0, 2 * math.pi, n + 1)
    cos, sin = np.cos(a), np.sin(a)
    tris = []
    for k in range(n):
        o0 = (r_out * cos[k], r_out * sin[k], z)
        o1 = (r_out * cos[k + 1], r_out * sin[k + 1], z)
        if r_in > 0:
            i0 = (r_in * cos[k], r_in * sin[k], z)
            i1 = (r_in * cos[k + 1], r_in * sin[k + 1], z)
            tris.append((i0, o0, o1))
            tris.append((i0, o1, i1))
        else:
            tris.append(((0.0, 0.0, z), o0, o1))
    return np.asarray(tris, dtype=float)


def write_stl(path: Path, triangles: np.ndarray, name: str) -> None:
    """Write an ASCII STL; coordinates with 12 significant digits."""
    lines = [f"solid {name}"]
    for t in triangles:
        nrm = np.cross(t[1] - t[0], t[2] - t[0])
        nrm = nrm / np.linalg.norm(nrm)
        lines.append(f"  facet normal {nrm[0]:.12g} {nrm[1]:.12g} {nrm[2]:.12g}")
        lines.append("    outer loop")
        for v in t:
            lines.append(f"      vertex {v[0]:.12g} {v[1]:.12g} {v[2]:.12g}")
        lines.append("    endloop")
        lines.append("  endfacet")
    lines.append(f"endsolid {name}")
    path.write_text("\n".join(lines) + "\n")


def plug_depth(grain_diameter: float) -> float:
    """How far (m) the closed plug sits below the plate: 0.02 d, more than a contact overlap at any
    stiffness silowf allows for a settled bed (δ/d ≈ 4e-3 at k = 2e4)."""
    return 0.02 * grain_diameter


def write_silo_meshes(directory: Path, silo_radius: float, orifice_radius: float, counter_z: float,
                      grain_diameter: float) -> dict[str, str]:
    """Write plate.stl, plug.stl and counter.stl into ``directory``; return their file names.

    The orifice edge is a polygon inscribed in the circle with chords ≤ d/4, so the rim deviates from
    the true circle by at most r (1 − cos(π/n)) ≲ d/400 for the sizes silowf allows.
    """
    directory.mkdir(parents=True, exist_ok=True)
    n_rim = ring_segments(orifice_radius, grain_diameter / 4.0)
    r_out = silo_radius + 2 * grain_diameter
    files = dict(MESH_FILES)
    write_stl(directory / files["plate"], annulus_triangles(orifice_radius, r_out, 0.0, n_rim), "plate")
    # The plug fills the orifice exactly (same rim vertices) a little below the plate, so a grain resting
    # on the plate never touches the plug as well (two mesh walls would both push it: double contacts).
    write_stl(directory / files["plug"], annulus_triangles(0.0, orifice_radius, -plug_depth(grain_diameter),
                                                           n_rim), "plug")
    write_stl(directory / files["counter"], annulus_triangles(0.0, r_out, counter_z, 48), "counter")
    return files
