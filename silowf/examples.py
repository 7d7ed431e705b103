"""``silowf examples -o DIR``: copy the example scenes and campaigns (package data) into a new folder.

Writes ``DIR/*.yaml`` (campaigns: ci, demo, paper-scaled, paper) and ``DIR/scenes/*.yaml`` (the scenes
they reference, ci-rods among them), so ``silowf render DIR/scenes/ci-spheres.yaml`` or ``silowf campaign
run DIR/ci.yaml`` work from an installed wheel. DIR must be new or empty; no file is ever overwritten.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from .errors import InputError
from .resources import example_files, examples_dir


def write_examples(out: Path) -> list[Path]:
    """Copy every example file into ``out`` (new or empty); return the written paths."""
    out = Path(out)
    if os.path.lexists(out):
        if out.is_symlink() or not out.is_dir():
            raise InputError(f"examples -o {out}: exists and is not a folder (give a new or empty folder)")
        if any(out.iterdir()):
            raise InputError(f"examples -o {out}: folder is not empty (give a new or empty folder; "
                             "nothing is overwritten)")
    src = examples_dir()
    rels = example_files()
    data = {rel: (src / rel).read_bytes() for rel in rels}  # read everything before writing anything
    written = []
    for rel, content in data.items():
        dest = out / rel
        dest.parent.mkdir(parents=True, exist_ok=True)
        with open(dest, "xb") as f:  # "x": an existing file is never overwritten
            f.write(content)
        written.append(dest)
    return written


def _cmd_examples(a: argparse.Namespace) -> int:
    written = write_examples(Path(a.output))
    for p in written:
        print(p)
    print(f"{len(written)} example files written to {a.output}; try: silowf render "
          f"{Path(a.output) / 'scenes' / 'ci-spheres.yaml'} -o deck/")
    return 0


def register(subparsers) -> None:
    """Add ``silowf examples`` to the CLI's subparsers."""
    e = subparsers.add_parser("examples", help="write the example scenes and campaigns into a new or empty folder")
    e.add_argument("-o", "--output", required=True, help="new or empty folder to write into")
    e.set_defaults(func=_cmd_examples)
