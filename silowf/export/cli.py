"""``silowf export SOURCE -o DIR [--format xdmf|vtp|h5md] [--frames …]`` (registered by :mod:`silowf.cli`)."""

from __future__ import annotations

import argparse

from silowf.export.formats import DEFAULT_FORMATS, ExportFormat


def _cmd_export(a: argparse.Namespace) -> int:
    from silowf.export.exporter import export

    formats = a.format or [f.value for f in DEFAULT_FORMATS]
    r = export(a.source, a.output, formats=formats, frames=a.frames)
    if r.frames:
        print(f"particles: {len(r.frames)} frames (t = {r.times_s[0]:.6g} … {r.times_s[-1]:.6g} s, "
              f"{min(r.points)}–{max(r.points)} grains per frame) as {', '.join(formats)}")
    for stem, names in r.snapshots.items():
        print(f"fields {stem}: {len(names)} snapshots ({', '.join(names)}) as VTK image data")
    print(f"wrote {len(r.files)} file{'s' * (len(r.files) != 1)} to {r.out_dir}")
    return 0


def register(subparsers) -> None:
    """Add ``silowf export`` to the CLI's subparsers."""
    e = subparsers.add_parser("export", help="particles and fields for ParaView/OVITO (XDMF, .pvd of .vtp/.vti)")
    e.add_argument("source", help="run directory, trajectory.h5 or a fields .h5 of 'silowf fields'")
    e.add_argument("-o", "--output", required=True,
                   help="new or empty folder, or one an earlier export wrote (only its files are replaced)")
    e.add_argument("--format", action="append", choices=[f.value for f in ExportFormat],
                   help="particle format; repeat for several (default: xdmf and vtp)")
    e.add_argument("--frames", default=None,
                   help="trajectory frames: START:STOP[:STEP] or comma-separated indices (default: all)")
    e.set_defaults(func=_cmd_export)
