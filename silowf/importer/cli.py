"""Command-line options shared by ``parse``, ``fields`` and ``import`` for dumps silowf did not write,
and the ``import`` sub-command."""

from __future__ import annotations

import argparse
from pathlib import Path

from silowf.argtypes import finite, positive
from silowf.errors import InputError
from silowf.io.foreign import DumpOptions

__all__ = ["add_dump_options", "dump_options", "dump_paths", "given_dump_options", "register"]


def add_dump_options(p: argparse.ArgumentParser, contacts: bool = True) -> None:
    """``--contacts``, ``--pair-local``, ``--local-columns`` (unless ``contacts`` is False: a command that
    reads no contacts), ``--dt``, ``--density``, ``--convert-units``."""
    if contacts:
        p.add_argument("--contacts", nargs="+", default=[], metavar="LOCALDUMP",
                       help="pair-contact local dumps (LIGGGHTS compute pair/gran/local, LAMMPS pair/local + "
                       "property/local)")
        p.add_argument("--pair-local", default=None, metavar="KEYWORDS",
                       help="keywords of the LIGGGHTS compute pair/gran/local behind --contacts, e.g. \"pos id "
                       "force contactPoint\" (the column order is LIGGGHTS' fixed one, not the keywords' order)")
        p.add_argument("--local-columns", default=None, metavar="NAMES",
                       help="names of the --contacts columns in order (e.g. LAMMPS: \"id_i id_j fx fy fz\")")
    p.add_argument("--dt", type=positive("time step", "s"), default=None,
                   help="engine time step in s (time = step × dt when the dump has no ITEM: TIME)")
    p.add_argument("--density", type=positive("grain density", "kg/m^3"), default=None,
                   help="grain density in kg/m^3 (mass = density × π d³/6 from the radius column, when the "
                   "dump has no mass column)")
    p.add_argument("--convert-units", action="store_true",
                   help="convert ITEM: UNITS cgs, micro or nano dumps to SI (other non-SI units are refused)")


#: The options of :func:`add_dump_options`, by their argparse destination.
_DUMP_OPTIONS = {"contacts": "--contacts", "pair_local": "--pair-local", "local_columns": "--local-columns",
                 "dt": "--dt", "density": "--density", "convert_units": "--convert-units"}


def given_dump_options(a: argparse.Namespace) -> list[str]:
    """The options of :func:`add_dump_options` given on the command line (for refusing them where the input
    is not a dump)."""
    return [opt for dest, opt in _DUMP_OPTIONS.items() if getattr(a, dest, None) not in (None, False, [])]


def dump_options(a: argparse.Namespace) -> DumpOptions:
    pair_local, local_columns = getattr(a, "pair_local", None), getattr(a, "local_columns", None)
    if pair_local is not None and local_columns is not None:
        raise InputError("--pair-local and --local-columns: give one of them")
    if (pair_local is not None or local_columns is not None) and not a.contacts:
        raise InputError(f"{'--pair-local' if pair_local is not None else '--local-columns'}: names the "
                         "columns of --contacts dumps; give --contacts LOCALDUMP…")
    return DumpOptions(
        dt_s=a.dt, density_kg_m3=a.density, convert_units=a.convert_units,
        pair_local=tuple(pair_local.split()) if pair_local is not None else None,
        local_columns=tuple(local_columns.split()) if local_columns is not None else None)


def dump_paths(verb: str, paths, contacts) -> tuple[list[Path], list[Path]]:
    """The dump files and contact files, each an existing regular file (InputError naming it)."""
    out = []
    for group in (paths, contacts):
        ps = [Path(p) for p in group]
        for p in ps:
            if not p.is_file():
                what = "a directory (give a run directory alone)" if p.is_dir() else "no such file"
                raise InputError(f"{verb}: {p}: {what}")
        out.append(ps)
    return out[0], out[1]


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
