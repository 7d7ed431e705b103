"""``silowf export RUN_DIR|TRAJECTORY.h5|FIELDS.h5|DUMP… -o DIR [--format xdmf|vtp|h5md] [--frames …]`` and, for
dumps silowf did not write, the foreign-dump options of ``parse``/``fields``/``import`` (registered by
:mod:`silowf.cli`)."""

from __future__ import annotations

import argparse

from silowf.export.formats import DEFAULT_FORMATS, ExportFormat
from silowf.importer.cli import add_dump_options, dump_options, given_dump_options


def _cmd_export(a: argparse.Namespace) -> int:
    from silowf.errors import InputError
    from silowf.export.exporter import dump_sources, export

    formats = a.format or [f.value for f in DEFAULT_FORMATS]
    given = given_dump_options(a)
    if given and dump_sources(a.sources) is None:
        raise InputError(f"export: {given[0]} applies to dump files, not to {a.sources[0]} (a silowf file already "
                         "holds SI masses and times)")
    r = export(a.sources, a.output, formats=formats, frames=a.frames, options=dump_options(a) if given else None)
    if r.frames:
        span = (f"t = {r.times_s[0]:.6g} … {r.times_s[-1]:.6g} s" if r.timed else
                f"timesteps {r.times_s[0]:.0f} … {r.times_s[-1]:.0f} as times: no ITEM: TIME and no --dt")
        print(f"particles: {len(r.frames)} frames ({span}, {min(r.points)}–{max(r.points)} grains per frame) as "
              f"{', '.join(formats)}")
    for stem, names in r.snapshots.items():
        print(f"fields {stem}: {len(names)} snapshots ({', '.join(names)}) as VTK image data")
    print(f"wrote {len(r.files)} file{'s' * (len(r.files) != 1)} to {r.out_dir}")
    return 0


def register(subparsers) -> None:
    """Add ``silowf export`` to the CLI's subparsers."""
    e = subparsers.add_parser("export", help="particles and fields for ParaView/OVITO (XDMF, .pvd of .vtp/.vti), "
                              "of a run or of dumps silowf did not write")
    e.add_argument("sources", nargs="+", metavar="SOURCE",
                   help="a run directory, trajectory.h5 or fields .h5 of 'silowf fields' (alone), or LIGGGHTS/LAMMPS "
                   "dump files (per-rank files, a multisphere bodies dump with its atom dump)")
    e.add_argument("-o", "--output", required=True,
                   help="new or empty folder, or one an earlier export wrote (only its files are replaced)")
    e.add_argument("--format", action="append", choices=[f.value for f in ExportFormat],
                   help="particle format; repeat for several (default: xdmf and vtp)")
    e.add_argument("--frames", default=None,
                   help="trajectory frames: START:STOP[:STEP] or comma-separated indices (default: all)")
    add_dump_options(e, contacts=False)  # the particle formats hold no contacts (docs/export.md)
    e.set_defaults(func=_cmd_export)
