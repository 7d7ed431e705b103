"""Dumps that silowf did not write: units, scaled coordinates, masses, times and contact column names.

* ``ITEM: UNITS`` (LAMMPS ``dump_modify units yes``): ``si`` (or no UNITS item: SI assumed) is read
  as is.  ``cgs``, ``micro`` and ``nano`` are converted to SI only when asked
  (``DumpOptions.convert_units``, CLI ``--convert-units``); without it, and always for ``lj``,
  ``real``, ``metal`` and ``electron`` (no fixed SI scale, or per-mole masses), the dump is refused.
* Scaled coordinates ``xs ys zs`` and ``xsu ysu zsu`` become ``x y z`` / ``xu yu zu`` with the frame's
  ``BOX BOUNDS`` (orthogonal or triclinic, LAMMPS' bounding-box form with the tilt factors).
* Contacts: a LIGGGHTS ``compute pair/gran/local`` writes its values in a fixed order whatever the
  order of the keywords (:data:`PAIR_GRAN_LOCAL`, from LIGGGHTS-PUBLIC 3.8
  ``src/compute_pair_gran_local.cpp``, which also places ``heatFlux`` last);
  :func:`pair_local_names` names the ``c_ID[k]`` columns from the keywords.  Its twin
  ``compute wall/gran/local`` (one row per grain–mesh-wall contact) fills the same slots with other
  values (:data:`WALL_GRAN_LOCAL`, from ``add_wall_1``/``add_wall_2`` of the same file);
  :func:`wall_local_names` names them.  Which file holds which contacts: :class:`ContactDump`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from silowf.errors import DumpFormatError
from silowf.io.dump_frame import DumpFrame

__all__ = ["ContactDump", "DumpOptions", "PAIR_GRAN_LOCAL", "SI_FACTORS", "WALL_GRAN_LOCAL", "pair_local_names", "to_si",
           "unscale", "wall_local_names"]


@dataclass(frozen=True)
class DumpOptions:
    """What a foreign dump may lack: ``dt_s`` [s] (time = step × dt when there is no ``ITEM: TIME``),
    ``density_kg_m3`` [kg/m^3] (sphere mass = ρ π d³/6 when there is no ``mass`` column),
    ``convert_units`` (accept cgs/micro/nano dumps, converted to SI), ``pair_local`` (the keywords of
    the LIGGGHTS ``compute pair/gran/local`` behind the contact dumps) or ``local_columns`` (the
    names of the contact dumps' columns in order, e.g. a LAMMPS ``compute property/local patom1
    patom2`` + ``compute pair/local fx fy fz``: ``id_i id_j fx fy fz``); ``wall_local`` (the keywords
    of the LIGGGHTS ``compute wall/gran/local`` behind the wall-contact dumps) or ``wall_columns``
    (their columns' names in order, e.g. ``id_i fx fy fz cx cy cz``)."""

    dt_s: float | None = None
    density_kg_m3: float | None = None
    convert_units: bool = False
    pair_local: tuple[str, ...] | None = None
    local_columns: tuple[str, ...] | None = None
    wall_local: tuple[str, ...] | None = None
    wall_columns: tuple[str, ...] | None = None


@dataclass(frozen=True)
class ContactDump:
    """A contact ``dump local`` given on the command line: ``path`` and ``role`` — ``"contacts"``
    (grain pairs, ``--contacts``) or ``"wall_contacts"`` (grain–wall, ``--wall-contacts``).  Path-like
    (``os.fspath`` gives the file), so it stands wherever a contact file's path does."""

    path: Path
    role: str = "contacts"

    def __fspath__(self) -> str:
        return str(self.path)

    @classmethod
    def of(cls, p) -> "ContactDump":
        """``p`` itself if it is one, else the pair-contact dump at path ``p``."""
        return p if isinstance(p, ContactDump) else cls(Path(p))


#: SI value of one unit of each quantity in the LAMMPS unit styles silowf converts (``units`` doc page)
SI_FACTORS = {
    "si": {"length": 1.0, "mass": 1.0, "time": 1.0, "velocity": 1.0, "force": 1.0},
    "cgs": {"length": 1e-2, "mass": 1e-3, "time": 1.0, "velocity": 1e-2, "force": 1e-5},
    "micro": {"length": 1e-6, "mass": 1e-15, "time": 1e-6, "velocity": 1.0, "force": 1e-9},
    "nano": {"length": 1e-9, "mass": 1e-21, "time": 1e-9, "velocity": 1.0, "force": 1e-12},
}
_LENGTH = ("x y z xu yu zu x_i y_i z_i x_j y_j z_j cx cy cz radius diameter shapex shapey shapez").split()
_QUANTITY = {**{k: "length" for k in _LENGTH},
             **{k: "velocity" for k in "vx vy vz vx_i vy_i vz_i vx_j vy_j vz_j vx_wall vy_wall vz_wall".split()},
             **{k: "force" for k in "fx fy fz fnx fny fnz ftx fty ftz".split()},
             **{k: "omega" for k in "omegax omegay omegaz wx wy wz".split()},
             "mass": "mass"}


def _factor(system: dict, quantity: str) -> float:
    return 1.0 / system["time"] if quantity == "omega" else system[quantity]


def to_si(frame: DumpFrame, convert: bool) -> None:
    """Check ``ITEM: UNITS`` of ``frame`` and convert its columns, box and time to SI in place."""
    u = frame.units
    if u is None or u == "si":
        return
    if u not in SI_FACTORS or not convert:
        how = ("pass --convert-units to convert it to SI" if u in SI_FACTORS else
               "dump in units si, cgs, micro or nano (converted with --convert-units)")
        raise frame.error(f"ITEM: UNITS {u}: silowf reads SI dumps; {how}")
    system = SI_FACTORS[u]
    for name in frame.names:
        q = _QUANTITY.get(name)
        if q is not None:
            frame.data[name] = np.asarray(frame.data[name], np.float64) * _factor(system, q)
    if frame.box is not None:
        frame.box = frame.box.copy()
        frame.box[:, :2] *= system["length"]  # tilt factors are lengths too
        if frame.box.shape[1] == 3:
            frame.box[:, 2] *= system["length"]
    if frame.time is not None:
        frame.time = frame.time * system["time"]
    frame.units = "si"


_SCALED = ((("xs", "ys", "zs"), ("x", "y", "z")), (("xsu", "ysu", "zsu"), ("xu", "yu", "zu")))


def unscale(frame: DumpFrame) -> None:
    """Add ``x y z`` (``xu yu zu``) computed from ``xs ys zs`` (``xsu ysu zsu``) and the box."""
    for scaled, plain in _SCALED:
        if not all(n in frame.data for n in scaled) or all(n in frame.data for n in plain):
            continue
        if frame.box is None:
            raise frame.error(f"scaled coordinates {' '.join(scaled)} need the frame's BOX BOUNDS")
        b = np.asarray(frame.box, np.float64)
        xy, xz, yz = (b[0, 2], b[1, 2], b[2, 2]) if b.shape[1] == 3 else (0.0, 0.0, 0.0)
        # LAMMPS writes the bounding box of a triclinic cell; recover xlo/xhi/ylo/yhi from it
        xlo = b[0, 0] - min(0.0, xy, xz, xy + xz)
        xhi = b[0, 1] - max(0.0, xy, xz, xy + xz)
        ylo, yhi = b[1, 0] - min(0.0, yz), b[1, 1] - max(0.0, yz)
        zlo, zhi = b[2, 0], b[2, 1]
        s = [np.asarray(frame.data[n], np.float64) for n in scaled]
        frame.data[plain[0]] = xlo + s[0] * (xhi - xlo) + s[1] * xy + s[2] * xz
        frame.data[plain[1]] = ylo + s[1] * (yhi - ylo) + s[2] * yz
        frame.data[plain[2]] = zlo + s[2] * (zhi - zlo)
        frame.names = frame.names + [p for p in plain if p not in frame.names]


#: LIGGGHTS ``compute pair/gran/local`` keywords in the order their values are written, with the
#: column names silowf gives them (``history``: as many ``history_k`` as the pair style stores)
PAIR_GRAN_LOCAL = (
    ("pos", ("x_i", "y_i", "z_i", "x_j", "y_j", "z_j")),
    ("vel", ("vx_i", "vy_i", "vz_i", "vx_j", "vy_j", "vz_j")),
    ("id", ("id_i", "id_j", "periodic")),
    ("force", ("fx", "fy", "fz")),
    ("force_normal", ("fnx", "fny", "fnz")),
    ("force_tangential", ("ftx", "fty", "ftz")),
    ("torque", ("tx", "ty", "tz")),
    ("torque_normal", ("tnx", "tny", "tnz")),
    ("torque_tangential", ("ttx", "tty", "ttz")),
    ("history", None),
    ("contactArea", ("contact_area",)),
    ("delta", ("delta",)),
    ("contactPoint", ("cx", "cy", "cz")),
    ("ms_id", ("body_i", "body_j")),
    ("heatFlux", ("heat_flux",)),
)
_DEFAULT_KEYWORDS = ("pos", "vel", "id", "force", "torque", "history", "contactArea")

#: ``compute wall/gran/local`` (the same C++ class): the values LIGGGHTS 3.8 writes into each keyword's slots
#: for a grain–mesh-wall contact (``pos``: the contact point, then the grain's centre; ``vel``: the wall's velocity
#: at the contact, then the grain's; ``id``: the mesh's index in the ``fix wall/gran`` mesh list, the
#: triangle id, the grain's atom id; ``force``: on the grain).  ``contactPoint`` slots are left unwritten
#: (the contact point is ``pos``' first three), and ``ms_id`` writes the grain's body id into its second
#: slot counted from the end of ``delta`` — inside the ``contactPoint`` slots when both are asked for:
#: see :func:`wall_local_names`.
WALL_GRAN_LOCAL = (
    ("pos", ("cx", "cy", "cz", "x_i", "y_i", "z_i")),
    ("vel", ("vx_wall", "vy_wall", "vz_wall", "vx_i", "vy_i", "vz_i")),
    ("id", ("mesh", "triangle", "id_i")),
    *(kv for kv in PAIR_GRAN_LOCAL if kv[0] not in ("pos", "vel", "id", "contactPoint", "ms_id", "heatFlux")),
    ("contactPoint", None),
    ("ms_id", None),
    ("heatFlux", ("heat_flux",)),
)


def _given(keywords: tuple[str, ...], table, option: str) -> list[str]:
    known = [k for k, _ in table]
    given = [k for k in keywords if k != "verbose"] or list(_DEFAULT_KEYWORDS)
    bad = [k for k in given if k not in known]
    if bad:
        raise DumpFormatError(f"{option} {' '.join(keywords)!r}: unknown keyword {bad[0]!r} (allowed: "
                              f"{' '.join(known)})")
    return given


def _history_count(keywords, given, fixed: int, ncol: int, where: str, option: str) -> int:
    nhist = ncol - fixed if "history" in given else 0
    if nhist < 0 or (nhist == 0 and "history" in given) or ("history" not in given and fixed != ncol):
        raise DumpFormatError(
            f"{where}: {option} {' '.join(keywords)!r} gives {fixed} columns"
            f"{' plus history' if 'history' in given else ''}, the dump has {ncol}")
    return nhist


def pair_local_names(keywords: tuple[str, ...], ncol: int, where: str) -> list[str]:
    """Column names of a ``compute pair/gran/local`` dump written with ``keywords`` (empty: the
    compute's defaults), checked against the dump's ``ncol`` columns."""
    given = _given(keywords, PAIR_GRAN_LOCAL, "--pair-local")
    fixed = sum(len(names) for k, names in PAIR_GRAN_LOCAL if k in given and names is not None)
    nhist = _history_count(keywords, given, fixed, ncol, where, "--pair-local")
    out: list[str] = []
    for k, names in PAIR_GRAN_LOCAL:
        if k in given:
            out.extend(names if names is not None else [f"history_{i + 1}" for i in range(nhist)])
    return out


def wall_local_names(keywords: tuple[str, ...], ncol: int, where: str) -> list[str]:
    """Column names of a ``compute wall/gran/local`` dump written with ``keywords`` (empty: the compute's
    defaults), checked against the dump's ``ncol`` columns; slots LIGGGHTS leaves unwritten are named
    ``unwritten_k``.  silowf needs ``pos id force`` (contact point, grain id, force on the grain)."""
    given = _given(keywords, WALL_GRAN_LOCAL, "--wall-local")
    missing = [k for k in ("pos", "id", "force") if k not in given]
    if missing:
        raise DumpFormatError(f"{where}: --wall-local {' '.join(keywords)!r}: silowf needs the keywords pos id "
                              f"force (contact point, grain id, force on the grain); {missing[0]!r} is missing")
    # after delta: 3 contactPoint + 2 ms_id slots, of which ms_id writes only the second (the body id)
    tail = 3 * ("contactPoint" in given) + 2 * ("ms_id" in given)
    fixed = tail + sum(len(names) for k, names in WALL_GRAN_LOCAL if k in given and names is not None)
    nhist = _history_count(keywords, given, fixed, ncol, where, "--wall-local")
    out: list[str] = []
    for k, names in WALL_GRAN_LOCAL:
        if k == "contactPoint":
            slots = [f"unwritten_{i + 1}" for i in range(tail)]
            if "ms_id" in given:
                slots[1] = "body_i"
            out.extend(slots)
        elif k in given and names is not None:
            out.extend(names)
        elif k == "history" and k in given:
            out.extend(f"history_{i + 1}" for i in range(nhist))
    return out
