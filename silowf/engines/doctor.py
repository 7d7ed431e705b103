"""``silowf doctor``: which engines are installed, their versions and the styles silowf relies on.

Every entry has a ``state`` (:class:`Health`): ``ok``; ``missing`` (not installed / not built);
``broken`` (installed but does not start: its probe failed, ``error`` says why); ``incomplete`` (starts
but lacks styles silowf's inputs use).
"""

from __future__ import annotations

import enum
import importlib
import importlib.util
import sys
from typing import Any

from ..errors import SilowfError
from .liggghts import runtime

#: Styles the LIGGGHTS decks use, by section of ``liggghts -h``.
REQUIRED_STYLES = {"Atom styles": ["sphere"], "Fix styles": ["multisphere", "mesh/surface",
                   "massflow/mesh", "wall/gran", "insert/pack", "move/mesh"],
                   "Compute styles": ["pair/gran/local", "wall/gran/local"]}
#: What superquadric rod decks use in addition (the superquadric build).
SUPERQUADRIC_STYLES = {"Atom styles": ["superquadric"], "Fix styles": ["nve/superquadric",
                       "particletemplate/superquadric"], "Surface models": ["superquadric"]}


class Health(str, enum.Enum):
    """How usable an engine is."""

    OK = "ok"
    MISSING = "missing"
    BROKEN = "broken"
    INCOMPLETE = "incomplete"


def _failed(state: Health, error: SilowfError | ImportError | str) -> dict[str, Any]:
    return {"state": state.value, "error": str(error)}


def _liggghts_entry(binary: str, required: dict[str, list[str]]) -> dict[str, Any]:
    """The binary's entry: BROKEN with the reason if its ``-h`` probe fails."""
    try:
        inf = runtime.info(binary)
    except SilowfError as e:
        return _failed(Health.BROKEN, e)
    missing = [f"{sec}: {n}" for sec, names in required.items() for n in names if not inf.has_style(sec, n)]
    return {"state": (Health.INCOMPLETE if missing else Health.OK).value, "binary": inf.binary,
            "version": inf.version, "atom_styles": inf.atom_styles, "superquadric": inf.has_superquadric,
            "multisphere": inf.has_multisphere, "missing_styles": missing, "mpi_launcher": runtime.launcher_in_use()}


def _default_entry() -> dict[str, Any]:
    try:
        binary = runtime.find_binary()
    except SilowfError as e:
        return _failed(Health.MISSING, e)
    return _liggghts_entry(binary, REQUIRED_STYLES)


def _superquadric_entry() -> dict[str, Any]:
    """The superquadric build (registered or $SILOWF_LIGGGHTS_SUPERQUADRIC), with its build record."""
    binary = runtime.superquadric_binary()
    if binary is None:
        return _failed(Health.MISSING, f"not built (no {runtime.registry_path()}); superquadric rods need "
                                       f"'{runtime.BUILD_COMMAND}' (about 8 CPU-minutes)")
    required = {k: list(v) for k, v in REQUIRED_STYLES.items()}
    for sec, names in SUPERQUADRIC_STYLES.items():
        required.setdefault(sec, []).extend(names)
    entry = _liggghts_entry(binary, required)
    if "error" in entry:
        return entry
    rec = runtime.read_registry() or {}
    if rec.get("binary") and str(rec["binary"]) == binary:
        entry["build"] = {k: rec.get(k) for k in ("built_unix", "make_wall_s", "make_cpu_s", "jobs", "recipe",
                                                  "contact_models", "disk_bytes")}
    return entry


def report() -> dict[str, Any]:
    out: dict[str, Any] = {"python": sys.version.split()[0], "liggghts": _default_entry(),
                           "liggghts_superquadric": _superquadric_entry()}
    for mod, key in (("cg._core", "cg"), ("silowf.reference._refstep", "reference")):
        try:
            m = importlib.import_module(mod)
            out[key] = {"state": Health.OK.value, "module": getattr(m, "__file__", "?")}
        except ImportError as e:
            out[key] = _failed(Health.MISSING, e)
    out["lammps"] = _lammps_entry()
    return out


def _lammps_entry() -> dict[str, Any]:
    if importlib.util.find_spec("lammps") is None:
        return _failed(Health.MISSING, "the lammps module is not installed ('pip install lammps mpich')")
    try:
        from .lammps import lammps_info
        li = lammps_info()
    except (SilowfError, ImportError) as e:
        return _failed(Health.BROKEN, e)
    missing = li.missing_packages + li.missing_styles
    return {"state": (Health.INCOMPLETE if missing else Health.OK).value, "module": li.module,
            "version": li.version, "packages": li.packages, "mpi_library": li.mpi_library, "missing": missing}


def print_report(r: dict[str, Any]) -> None:
    print(f"python {r['python']}")
    for key in ("liggghts", "liggghts_superquadric", "lammps", "cg", "reference"):
        if key not in r:
            continue
        v = r[key]
        label = "  +superq." if key == "liggghts_superquadric" else key
        state = v["state"] if v["state"] == Health.OK.value else v["state"].upper()
        if "error" in v:
            print(f"{label:10s} {state:8s} {v['error']}")
            continue
        if key in ("liggghts", "liggghts_superquadric"):
            print(f"{label:10s} {state:8s} {v['binary']} (version {v['version']}), MPI launcher: {v['mpi_launcher']}")
            print(f"{'':10s}          atom styles: {', '.join(v['atom_styles'])}")
            print(f"{'':10s}          multisphere: {'yes' if v['multisphere'] else 'no'}, superquadric: "
                  f"{'yes' if v['superquadric'] else 'no (atom_style superquadric not compiled in)'}")
            if v["missing_styles"]:
                print(f"{'':10s}          MISSING styles: {', '.join(v['missing_styles'])}")
            if v.get("build"):
                b = v["build"]
                print(f"{'':10s}          built by silowf: make {b['make_wall_s']} s wall / {b['make_cpu_s']} CPU-s "
                      f"(-j{b['jobs']}), recipe {b['recipe']}, contact models: hooke/stiffness only")
        elif key == "lammps":
            print(f"{key:10s} {state:8s} {v['module']} (version {v['version']}), MPI library {v['mpi_library']}")
            print(f"{'':10s}          packages: {', '.join(v['packages'])}")
            if v["missing"]:
                print(f"{'':10s}          MISSING: {', '.join(v['missing'])}")
        else:
            print(f"{key:10s} {state:8s} {v['module']}")
