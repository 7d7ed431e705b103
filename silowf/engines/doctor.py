"""``silowf doctor``: which engines are installed, their versions and the styles silowf relies on."""

from __future__ import annotations

import importlib
import sys
from typing import Any

from ..errors import SilowfError
from . import liggghts

#: Styles the LIGGGHTS decks use, by section of ``liggghts -h``.
REQUIRED_STYLES = {"Atom styles": ["sphere"], "Fix styles": ["multisphere", "mesh/surface",
                   "massflow/mesh", "wall/gran", "insert/pack", "move/mesh"],
                   "Compute styles": ["pair/gran/local", "wall/gran/local"]}


def report() -> dict[str, Any]:
    out: dict[str, Any] = {"python": sys.version.split()[0]}
    try:
        inf = liggghts.info()
        out["liggghts"] = {"binary": inf.binary, "version": inf.version, "atom_styles": inf.atom_styles,
                           "superquadric": inf.has_superquadric, "multisphere": inf.has_multisphere,
                           "missing_styles": [f"{sec}: {n}" for sec, names in REQUIRED_STYLES.items()
                                              for n in names if not inf.has_style(sec, n)],
                           "mpi_launcher": liggghts.mpi_launcher()}
    except SilowfError as e:
        out["liggghts"] = {"error": str(e)}
    for mod, key in (("cg._core", "cg"), ("silowf.reference._refstep", "reference")):
        try:
            m = importlib.import_module(mod)
            out[key] = {"module": getattr(m, "__file__", "?")}
        except ImportError as e:
            out[key] = {"error": str(e)}
    try:
        import lammps  # noqa: F401
        out["lammps"] = {"module": lammps.__file__}
    except ImportError:
        out["lammps"] = {"error": "Python module 'lammps' not installed (pip install lammps)"}
    return out


def print_report(r: dict[str, Any]) -> None:
    print(f"python {r['python']}")
    for key in ("liggghts", "lammps", "cg", "reference"):
        v = r[key]
        if "error" in v:
            print(f"{key:10s} MISSING  {v['error']}")
            continue
        if key == "liggghts":
            print(f"{key:10s} ok       {v['binary']} (version {v['version']}), MPI launcher: {v['mpi_launcher']}")
            print(f"{'':10s}          atom styles: {', '.join(v['atom_styles'])}")
            print(f"{'':10s}          multisphere: {'yes' if v['multisphere'] else 'no'}, superquadric: "
                  f"{'yes' if v['superquadric'] else 'no (atom_style superquadric not compiled in)'}")
            if v["missing_styles"]:
                print(f"{'':10s}          MISSING styles: {', '.join(v['missing_styles'])}")
        else:
            print(f"{key:10s} ok       {v['module']}")
