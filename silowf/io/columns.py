"""Dump columns -> silowf's quantities: which file plays which role, the column names looked for, SI units.

``ROLES`` are the kinds of dump a trajectory is made of; a file's role comes from its stem
(``STEM_ROLE``) or its columns (:func:`classify`).  The name tuples (``POS``, ``VEL`` ...) list the
column spellings accepted for each quantity, first match wins.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from silowf.errors import DumpFormatError
from silowf.io.dump_frame import DumpFrame
from silowf.io.dumps import DumpReader

ROLES = ("atoms", "bodies", "contacts", "wall_contacts")
STEM_ROLE = {
    "grains": "atoms", "atoms": "atoms", "particles": "atoms",
    "bodies": "bodies", "body": "bodies", "rods": "bodies",
    "contacts": "contacts", "pairs": "contacts", "pair_contacts": "contacts",
    "wall_contacts": "wall_contacts", "walls": "wall_contacts", "wall": "wall_contacts",
}
CNAME = re.compile(r"^c_[^\[\]]+\[\d+\]$")

UNITS = {
    "id": "1", "mass": "kg", "volume": "m^3", "length": "m", "diameter": "m",
    "step": "1", "time": "s", "position": "m", "velocity": "m/s", "axis": "1",
    "quaternion": "1", "angular_velocity": "rad/s", "present": "1", "box": "m",
    "body": "1", "atom_id": "1", "offset": "1", "i": "1", "j": "1", "force": "N",
    "contact_point": "m", "wall": "1", "atom_i": "1", "atom_j": "1", "wall_mesh": "1",
}
TS_UNITS = {"time_s": "s", "discharged_mass_kg": "kg", "discharged_count": "1",
             "basal_force_N": "N", "n_atoms": "1", "ke_J": "J"}

POS = (("x", "y", "z"), ("xu", "yu", "zu"))
VEL = (("vx", "vy", "vz"),)
OMEGA = (("omegax", "omegay", "omegaz"), ("wx", "wy", "wz"))
QUAT = (("qw", "qx", "qy", "qz"), ("quatw", "quati", "quatj", "quatk"))
AXIS = (("ax", "ay", "az"), ("ex", "ey", "ez"))
#: LIGGGHTS superquadric ``dump custom`` keywords: half-axes (a1, a2, a3) in m and blockiness (n1, n2)
SQ_SHAPE = ("shapex", "shapey", "shapez")
SQ_BLOCKINESS = ("blockiness1", "blockiness2")
#: LIGGGHTS superquadric orientation (w, x, y, z): rotates the local z (the rod axis) onto the lab frame
SQ_QUAT = (("quat1", "quat2", "quat3", "quat4"),)


# ====================================================================== helpers
def pick(frame: DumpFrame, options) -> tuple[str, ...] | None:
    for names in options:
        if all(n in frame.data for n in names):
            return names
    return None


def load_json(obj, what: str) -> dict | None:
    if obj is None:
        return None
    if isinstance(obj, Mapping):
        return dict(obj)
    p = Path(obj)
    try:
        return json.loads(p.read_text())
    except OSError as exc:
        raise DumpFormatError(f"{p}: cannot read {what}: {exc.strerror}") from exc
    except ValueError as exc:
        raise DumpFormatError(f"{p}: {what} is not valid JSON: {exc}") from exc


def get(d: Mapping | None, *path, default=None):
    cur: Any = d
    for k in path:
        if not isinstance(cur, Mapping) or k not in cur:
            return default
        cur = cur[k]
    return cur


def first_header(path: Path) -> tuple[str, list[str]]:
    """(kind, raw column names) of the first frame of a dump."""
    with DumpReader(path, validate=False) as rd:
        h = rd._scan_header(0, 0)
        if h is None or isinstance(h, str):
            raise DumpFormatError(f"{path}: no complete frame header (empty or truncated dump)")
        return h.kind, h.names


def classify(path: Path, columns: Mapping | None) -> tuple[str, list[str] | None]:
    """Role of a dump file and the column names to apply (None = keep the header's)."""
    kind, raw = first_header(path)
    stem = path.name.split(".")[0].lower()
    if kind == "atoms":
        if STEM_ROLE.get(stem) == "bodies" or set(SQ_SHAPE + SQ_BLOCKINESS) <= set(raw):
            # one atom per rod (superquadrics): a per-atom bodies dump
            return "bodies", (list(columns[stem]) if columns and stem in columns else None)
        return "atoms", None
    named = not all(CNAME.match(n) for n in raw)
    ms = multisphere_names(raw)
    if ms is not None and not (columns and stem in columns):
        return "bodies", ms
    role = None
    if columns and stem in columns:
        role = STEM_ROLE.get(stem, stem)
        names = list(columns[stem])
        return role, names
    role = STEM_ROLE.get(stem)
    if role is None:
        if "wall" in stem:
            role = "wall_contacts"
        elif "bod" in stem:
            role = "bodies"
        elif "contact" in stem or "pair" in stem:
            role = "contacts"
    if named:
        names = raw
        if role is None:
            s = set(raw)
            if {"id_i", "id_j"} <= s:
                role = "contacts"
            elif "id_i" in s:
                role = "wall_contacts"
            elif {"id", "x", "y", "z"} <= s:
                role = "bodies"
        if role is None:
            raise DumpFormatError(f"{path}: cannot tell what this local dump holds (columns {raw})")
        return role, None
    if not columns:
        raise DumpFormatError(
            f"{path}: local dump columns are only named c_ID[k]; pass the column list "
            "(dumps/columns.json) to interpret them"
        )
    if role is None:
        match = [k for k, v in columns.items() if len(v) == len(raw)]
        if len(match) != 1:
            raise DumpFormatError(
                f"{path}: cannot tell which column list of columns.json applies ({len(raw)} columns)"
            )
        role = STEM_ROLE.get(match[0], match[0])
        return role, list(columns[match[0]])
    key = role if role in columns else None
    if key is None:
        raise DumpFormatError(f"{path}: columns.json has no '{role}' entry")
    return role, list(columns[key])


def superquadric_sizes(frame: DumpFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(diameter, tip-to-tip length, volume) [m, m, m^3] of each row of a LIGGGHTS superquadric dump, None
    unless it has ``shapex shapey shapez blockiness1 blockiness2``. LIGGGHTS' body is (|x/a1|^n2 + |y/a2|^n2)^(n1/n2)
    + |z/a3|^n1 <= 1 with the rod axis along local z (:mod:`silowf.engines.liggghts.superquadric`), so
    d = 2 a1 and L = 2 a3 where the cross-section is a circle (a1 = a2, n2 = 2); NaN for other rows,
    which are no rods. The volume of every row is exact: V = 2 a1 a2 a3 ε1 ε2 B(ε1/2 + 1, ε1) B(ε2/2, ε2/2),
    ε1 = 2/n1, ε2 = 2/n2 (Jaklič et al. 2000, eq. 2.60; B: Euler's beta), the volume LIGGGHTS' own mass
    is ρ times. LAMMPS' ellipsoid ``shapex…`` (diameters, and no blockiness) are not read."""
    from silowf.engines.liggghts.superquadric import superquadric_volume

    if not all(n in frame.data for n in SQ_SHAPE + SQ_BLOCKINESS):
        return None
    a1, a2, a3 = (np.asarray(frame[n], dtype=np.float64) for n in SQ_SHAPE)
    n1, n2 = (np.asarray(frame[n], dtype=np.float64) for n in SQ_BLOCKINESS)
    round_section = np.isclose(a1, a2, rtol=1e-9, atol=0.0) & (n2 == 2.0)
    volume = np.vectorize(superquadric_volume, otypes=[np.float64])(a1, a2, a3, n1, n2) if a1.size \
        else np.zeros(0)
    return np.where(round_section, 2.0 * a1, np.nan), np.where(round_section, 2.0 * a3, np.nan), volume


def superquadric_orientation(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(axis, quaternion) in the trajectory convention (docs/formats.md) of (n, 4) unit LIGGGHTS
    superquadric quaternions q (``quat1..4``): the axis R(q) e_z and q ⊗ r, where r = (√½, 0, −√½, 0)
    rotates e_x onto e_z (as :data:`silowf.engines.liggghts.superquadric.DUMP_VARIABLES` in silowf's decks)."""
    w, x, y, z = q.T
    axis = np.stack([2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)], axis=1)
    c = np.sqrt(0.5)
    return axis, c * np.stack([w + y, x + z, y - w, z - x], axis=1)


def require(frame: DumpFrame, names: Iterable[str], role: str) -> None:
    missing = [n for n in names if n not in frame.data]
    if missing:
        raise DumpFormatError(
            f"{frame.path}: frame {frame.index} (timestep {frame.step}): the {role} dump lacks "
            f"column(s) {', '.join(missing)} (has {' '.join(frame.names)})"
        )


def index_of(sorted_ids: np.ndarray, ids: np.ndarray, frame: DumpFrame, col: str,
              what: str) -> np.ndarray:
    """Rows of ``ids`` in ``sorted_ids``; unknown ids raise a DumpFormatError naming the line."""
    ids = np.asarray(ids)
    if ids.dtype.kind == "f":
        ids = ids.astype(np.int64)
    idx = np.searchsorted(sorted_ids, ids)
    idx_c = np.minimum(idx, max(len(sorted_ids) - 1, 0))
    ok = (idx < len(sorted_ids)) & (sorted_ids[idx_c] == ids) if len(sorted_ids) else np.zeros(len(ids), bool)
    if not np.all(ok):
        r = int(np.argmax(~ok))
        raise frame.error(f"id out of range: {col} = {int(ids[r])} is not a known {what}", row=r)
    return idx


# Only filters every HDF5 build decodes (h5dump, MATLAB, Julia, ParaView): gzip (deflate) + shuffle.


def contact_names(dump, opts, columns: Mapping | None) -> list[str] | None:
    """Column names of a contact local dump (:class:`silowf.io.foreign.ContactDump`: a path is a pair-contact
    dump) given with ``--contacts`` or ``--wall-contacts``: from the LIGGGHTS ``compute pair/gran/local`` /
    ``wall/gran/local`` keywords (``opts.pair_local`` / ``opts.wall_local``), an explicit list
    (``opts.local_columns`` / ``opts.wall_columns``), a ``columns.json`` list, or the header itself when it
    names them."""
    from silowf.io.foreign import ContactDump, pair_local_names, wall_local_names

    dump = ContactDump.of(dump)
    path, wall = dump.path, dump.role == "wall_contacts"
    kind, raw = first_header(path)
    if kind != "entries":
        raise DumpFormatError(f"{path}: a contact dump must be a 'dump local' (ITEM: ENTRIES), found "
                              "ITEM: ATOMS")
    keywords, names = (opts.wall_local, opts.wall_columns) if wall else (opts.pair_local, opts.local_columns)
    if keywords is not None:
        return (wall_local_names if wall else pair_local_names)(tuple(keywords), len(raw), str(path))
    if names is not None:
        if len(names) != len(raw):
            raise DumpFormatError(f"{path}: {'--wall-columns' if wall else '--local-columns'} names {len(names)} "
                                  f"columns, the dump has {len(raw)} ({' '.join(raw[:6])} ...)")
        return list(names)
    if all(CNAME.match(n) for n in raw):
        if columns and dump.role in columns:
            return list(columns[dump.role])
        if wall:
            raise DumpFormatError(
                f"{path}: the wall-contact dump's columns are only named c_ID[k]; give the keywords of its "
                "compute wall/gran/local (--wall-local \"pos id force\") or the column names "
                "(--wall-columns \"id_i fx fy fz cx cy cz\")")
        raise DumpFormatError(
            f"{path}: the contact dump's columns are only named c_ID[k]; give the keywords of its "
            "compute pair/gran/local (--pair-local \"pos id force contactPoint\") or the column names "
            "(--local-columns \"id_i id_j fx fy fz\")")
    return None


def contact_points(frame: DumpFrame, rods: bool) -> np.ndarray:
    """(n, 3) contact points of a pair-contact frame: ``cx cy cz``; for spheres without them the
    midpoint of ``x_i … z_j`` (on the branch, which is all the contact stress of spheres needs), else
    NaN (the coarse-graining then takes the straight branch r_i -> r_j)."""
    if all(n in frame.data for n in ("cx", "cy", "cz")):
        return frame.columns(("cx", "cy", "cz"))
    pos = ("x_i", "y_i", "z_i", "x_j", "y_j", "z_j")
    if not rods and all(n in frame.data for n in pos):
        p = frame.columns(pos)
        return 0.5 * (p[:, :3] + p[:, 3:])
    if not rods:
        return np.full((frame.n, 3), np.nan)  # unknown: the fields use the straight branch
    raise frame.error(f"rod contacts need their points cx cy cz (keyword contactPoint); the dump has "
                      f"{' '.join(frame.names)}")


def first_of_pairs(ai: np.ndarray, aj: np.ndarray) -> np.ndarray:
    """Mask of the first row of each unordered pair {ai, aj}: a pair listed twice (both orders, by
    two ranks or with newton off) is counted once."""
    if ai.size == 0:
        return np.ones(0, bool)
    lo, hi = np.minimum(ai, aj), np.maximum(ai, aj)
    key = np.stack([lo, hi], axis=1)
    _, first = np.unique(key, axis=0, return_index=True)
    mask = np.zeros(ai.size, bool)
    mask[first] = True
    return mask


#: LIGGGHTS ``compute ID all multisphere property P`` -> silowf's names of its values (per component)
_MS_PROPERTY = {"id_multisphere": ("id",), "xcm": ("x", "y", "z"), "vcm": ("vx", "vy", "vz"),
                "omega": ("omegax", "omegay", "omegaz"), "quat": ("qw", "qx", "qy", "qz"),
                "masstotal": ("mass",), "ex_space": ("ax", "ay", "az")}
_MS_COLUMN = re.compile(r"^c_(?P<id>\w+?)(?:\[(?P<k>\d+)\])?$")


def multisphere_names(raw: list[str]) -> list[str] | None:
    """silowf's names for the columns of a bodies ``dump local`` of LIGGGHTS ``compute … multisphere
    property`` values, recognised by compute IDs that end in the property (``c_body_xcm[1]`` -> ``x``,
    ``c_body_id_multisphere`` -> ``id``); None unless one column is ``…id_multisphere``."""
    out = []
    found = False
    for name in raw:
        m = _MS_COLUMN.match(name)
        new = name
        if m:
            for prop, comps in _MS_PROPERTY.items():
                if m["id"] == prop or m["id"].endswith("_" + prop):
                    k = int(m["k"]) if m["k"] else 1
                    if 1 <= k <= len(comps):
                        new = comps[k - 1]
                        found |= prop == "id_multisphere"
                    break
        out.append(new)
    return out if found else None
