"""Command-line options shared by ``parse``, ``fields`` and ``import`` for dumps silowf did not write,
and the ``import`` sub-command."""

from __future__ import annotations

import argparse
from pathlib import Path

from silowf.argtypes import finite, positive
from silowf.errors import InputError
from silowf.io.foreign import ContactDump, DumpOptions

__all__ = ["add_dump_options", "dump_options", "dump_paths", "given_dump_options", "register"]


class _ContactFiles(argparse.Action):
    """``--contacts`` / ``--wall-contacts``: both extend ``contacts`` with :class:`ContactDump` entries of
    their role (one list, in the order given)."""

    def __init__(self, *args, role: str, **kwargs):
        self.role = role
        super().__init__(*args, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        have = list(getattr(namespace, self.dest, None) or [])
        setattr(namespace, self.dest, have + [ContactDump(Path(v), self.role) for v in values])


def add_dump_options(p: argparse.ArgumentParser, contacts: bool = True) -> None:
    """``--contacts``, ``--pair-local``, ``--local-columns``, ``--wall-contacts``, ``--wall-local``,
    ``--wall-columns`` (unless ``contacts`` is False: a command that reads no contacts), ``--dt``,
    ``--density``, ``--convert-units``."""
    if contacts:
        p.add_argument("--contacts", nargs="+", default=[], metavar="LOCALDUMP", action=_ContactFiles,
                       role="contacts", help="pair-contact local dumps (LIGGGHTS compute pair/gran/local, LAMMPS "
                       "pair/local + property/local)")
        p.add_argument("--pair-local", default=None, metavar="KEYWORDS",
                       help="keywords of the LIGGGHTS compute pair/gran/local behind --contacts, e.g. \"pos id "
                       "force contactPoint\" (the column order is LIGGGHTS' fixed one, not the keywords' order)")
        p.add_argument("--local-columns", default=None, metavar="NAMES",
                       help="names of the --contacts columns in order (e.g. LAMMPS: \"id_i id_j fx fy fz\")")
        p.add_argument("--wall-contacts", nargs="+", dest="contacts", metavar="LOCALDUMP", action=_ContactFiles,
                       role="wall_contacts", help="grain-wall contact local dumps (LIGGGHTS compute "
                       "wall/gran/local: mesh walls only)")
        p.add_argument("--wall-local", default=None, metavar="KEYWORDS",
                       help="keywords of the LIGGGHTS compute wall/gran/local behind --wall-contacts; it needs "
                       "\"pos id force\" (column order fixed by LIGGGHTS, as for --pair-local)")
        p.add_argument("--wall-columns", default=None, metavar="NAMES",
                       help="names of the --wall-contacts columns in order (needed: \"id_i fx fy fz cx cy cz\")")
    p.add_argument("--dt", type=positive("time step", "s"), default=None,
                   help="engine time step in s (time = step × dt when the dump has no ITEM: TIME)")
    p.add_argument("--density", type=positive("grain density", "kg/m^3"), default=None,
                   help="grain density in kg/m^3 (mass = density × π d³/6 from the radius column, when the "
                   "dump has no mass column)")
    p.add_argument("--convert-units", action="store_true",
                   help="convert ITEM: UNITS cgs, micro or nano dumps to SI (other non-SI units are refused)")


#: The options of :func:`add_dump_options`, by their argparse destination (``contacts``: by the role of
#: the files given).
_DUMP_OPTIONS = {"pair_local": "--pair-local", "local_columns": "--local-columns", "wall_local": "--wall-local",
                 "wall_columns": "--wall-columns", "dt": "--dt", "density": "--density",
                 "convert_units": "--convert-units"}
_CONTACT_OPTION = {"contacts": "--contacts", "wall_contacts": "--wall-contacts"}


def given_dump_options(a: argparse.Namespace) -> list[str]:
    """The options of :func:`add_dump_options` given on the command line (for refusing them where the input
    is not a dump)."""
    roles = {c.role for c in getattr(a, "contacts", None) or []}
    return ([opt for role, opt in _CONTACT_OPTION.items() if role in roles]
            + [opt for dest, opt in _DUMP_OPTIONS.items() if getattr(a, dest, None) not in (None, False, [])])


def _column_names(a: argparse.Namespace, role: str, keywords: str, names: str) -> tuple:
    """(keywords, names) of the ``role`` contact dumps: at most one given, and only with such dumps."""
    kw, nm = (getattr(a, opt[2:].replace("-", "_"), None) for opt in (keywords, names))
    if kw is not None and nm is not None:
        raise InputError(f"{keywords} and {names}: give one of them")
    if (kw is not None or nm is not None) and not any(c.role == role for c in a.contacts):
        raise InputError(f"{keywords if kw is not None else names}: names the columns of {_CONTACT_OPTION[role]} "
                         f"dumps; give {_CONTACT_OPTION[role]} LOCALDUMP…")
    return (tuple(kw.split()) if kw is not None else None), (tuple(nm.split()) if nm is not None else None)


def dump_options(a: argparse.Namespace) -> DumpOptions:
    pair_local, local_columns = _column_names(a, "contacts", "--pair-local", "--local-columns")
    wall_local, wall_columns = _column_names(a, "wall_contacts", "--wall-local", "--wall-columns")
    return DumpOptions(dt_s=a.dt, density_kg_m3=a.density, convert_units=a.convert_units, pair_local=pair_local,
                       local_columns=local_columns, wall_local=wall_local, wall_columns=wall_columns)


def dump_paths(verb: str, paths, contacts) -> tuple[list[Path], list[ContactDump]]:
    """The dump files and contact files (:class:`ContactDump`: pair or wall), each an existing regular file
    (InputError naming it)."""
    dumps, cdumps = [Path(p) for p in paths], [ContactDump.of(c) for c in contacts]
    for p in dumps + [c.path for c in cdumps]:
        if not p.is_file():
            what = "a directory (give a run directory alone)" if p.is_dir() else "no such file"
            raise InputError(f"{verb}: {p}: {what}")
    return dumps, cdumps


def _cmd_import(a: argparse.Namespace) -> int:
    from .run_import import SiloSpec, import_run

    dumps, contacts = dump_paths("import", a.dumps, a.contacts)
    opts = dump_options(a)
    silo = SiloSpec(a.silo_diameter, a.orifice_diameter, a.orifice_height)
    ts = None
    if a.timeseries is not None:
        ts = Path(a.timeseries)
        if not ts.is_file():
            raise InputError(f"--timeseries {ts}: no such file")
    out = import_run(dumps, Path(a.output), silo, contacts=contacts, options=opts, overwrite=a.overwrite,
                     timeseries=ts)
    print(f"wrote {out}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("import", help="a run directory from dumps silowf did not write (then fields, report)")
    p.add_argument("dumps", nargs="+", metavar="DUMP")
    p.add_argument("-o", "--output", required=True, help="run directory to create")
    p.add_argument("--silo-diameter", type=positive("silo diameter", "m"), required=True, help="in m")
    p.add_argument("--orifice-diameter", type=positive("orifice diameter", "m"), required=True, help="in m")
    p.add_argument("--orifice-height", type=finite("z", "m"), default=0.0,
                   help="z of the orifice plane in m (default 0); grains above it are in the silo")
    p.add_argument("--overwrite", action="store_true", help="replace a run directory silowf wrote")
    p.add_argument("--timeseries", default=None, metavar="FILE",
                   help="fix print file with '# time_s discharged_mass_kg [basal_force_N]' columns (SI): the "
                   "discharge curve from it instead of from the frames")
    add_dump_options(p)
    p.set_defaults(func=_cmd_import)
