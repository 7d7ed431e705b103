"""Column layouts of the local dumps every engine writes (``dumps/bodies.dump``, ``contacts.dump``,
``wall_contacts.dump``; file names in :mod:`silowf.rundir`), named in each run's ``dumps/columns.json``.

The order is LIGGGHTS' (fixed by its code, not by keyword order: pos, vel, id, force, …, contactPoint,
ms_id); LAMMPS and the reference engine write the same layout. Lengths in m, velocities in m/s, forces in N.
"""

from __future__ import annotations

#: One ``compute multisphere property P`` per property (a compute with several gives no local array):
#: the property and the body columns it gives.
BODY_PROPERTIES = {"id_multisphere": ["id"], "xcm": ["x", "y", "z"], "vcm": ["vx", "vy", "vz"],
                   "omega": ["omegax", "omegay", "omegaz"], "quat": ["qw", "qx", "qy", "qz"],
                   "masstotal": ["mass"], "ex_space": ["ax", "ay", "az"]}
BODY_COLUMNS = [c for cols in BODY_PROPERTIES.values() for c in cols]
CONTACT_COLUMNS = ["x_i", "y_i", "z_i", "x_j", "y_j", "z_j", "id_i", "id_j", "periodic",
                   "fx", "fy", "fz", "cx", "cy", "cz"]
#: Rods (multisphere): the two grains' body ids after the sphere columns.
CONTACT_COLUMNS_MS = CONTACT_COLUMNS + ["body_i", "body_j"]
#: compute wall/gran/local with ``pos id force``: contact point, grain centre, mesh, triangle, grain id,
#: force on the grain.
WALL_CONTACT_COLUMNS = ["cx", "cy", "cz", "x_i", "y_i", "z_i", "mesh", "triangle", "id_i", "fx", "fy", "fz"]


def columns_record(multisphere: bool) -> dict[str, list[str]]:
    """Content of ``dumps/columns.json`` for a run with (``multisphere``) or without rigid bodies."""
    return {"bodies": BODY_COLUMNS,
            "contacts": CONTACT_COLUMNS_MS if multisphere else CONTACT_COLUMNS,
            "wall_contacts": WALL_CONTACT_COLUMNS}
