"""``silowf engines …``: engine maintenance verbs (``build-liggghts --superquadric``). Wired by ``register``."""

from __future__ import annotations

import argparse
import json

from ..errors import InputError


def _cmd_build_liggghts(a: argparse.Namespace) -> int:
    if not a.superquadric:
        raise InputError("engines build-liggghts: only '--superquadric' builds are made here; the standard "
                         "binary comes from the Debian package ('apt-get install liggghts')")
    if a.jobs is not None and a.jobs < 1:
        raise InputError(f"--jobs: must be >= 1 (got {a.jobs})")
    from .liggghts import build
    record = build.build(prefix=a.prefix, jobs=a.jobs, source=a.source, install_deps=not a.no_install_deps,
                         keep_build=a.keep_build, force=a.force)
    if a.json:
        print(json.dumps(record, indent=1))
    return 0


def register(subparsers) -> None:
    """Add ``engines`` with its verbs to the top-level ``silowf`` subparsers."""
    eng = subparsers.add_parser("engines", help="engine maintenance (build LIGGGHTS with superquadrics)")
    verbs = eng.add_subparsers(dest="engines_verb", metavar="VERB")
    verbs.required = True
    b = verbs.add_parser(
        "build-liggghts",
        help="build LIGGGHTS 3.8.0 with superquadrics into ~/.cache/silowf and register it (~8 CPU-min)",
        description="Builds LIGGGHTS 3.8.0 from Debian's source package with atom_style superquadric and only "
                    "silowf's contact models, into a user cache directory (never over the system binary), and "
                    "registers it for superquadric scenes. Takes about 8 CPU-minutes and ~100 MB while building.")
    b.add_argument("--superquadric", action="store_true", required=True,
                   help="enable superquadric particles (the only build offered)")
    b.add_argument("--jobs", "-j", type=int, default=None, help="parallel compile jobs (default: CPU count)")
    b.add_argument("--prefix", default=None,
                   help="install PREFIX/bin/liggghts (default: the cache dir ~/.cache/silowf/liggghts-superquadric)")
    b.add_argument("--source", default=None, help="the upstream tarball liggghts_3.8.0+repack1.orig.tar.xz "
                   "(default: fetched with apt-get source)")
    b.add_argument("--no-install-deps", action="store_true",
                   help="never run apt-get install for missing build tools (just name them)")
    b.add_argument("--keep-build", action="store_true", help="keep the ~90 MB build tree")
    b.add_argument("--force", action="store_true", help="rebuild even if this recipe's build is registered")
    b.add_argument("--json", action="store_true", help="print the registry record")
    b.set_defaults(func=_cmd_build_liggghts)
