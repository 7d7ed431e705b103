"""``silowf`` command line. Exit status: 0 ok, 2 bad input, 3 engine failure, 4 interrupted, 1 other."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

from . import __version__
from .argtypes import positive
from .errors import InputError, SilowfError


def _cmd_run(a: argparse.Namespace) -> int:
    from .rundir import check_claim
    from .runner import check_engine, ranks_option, run_scene, scene_for_engine, seconds_option
    from .scene import load_scene
    from .cost import print_estimate

    ranks = ranks_option(a.np)
    wall_time = seconds_option("--wall-time", a.wall_time)
    hang_timeout = seconds_option("--hang-timeout", a.hang_timeout)
    scene = scene_for_engine(load_scene(a.scene), a.engine)
    check_engine(scene, scene.engine, ranks)
    check_claim(a.output, a.overwrite)  # refused before the estimate is printed
    print_estimate(scene, scene.engine, ranks, probe_first=True)
    s = run_scene(scene, a.output, ranks=ranks, overwrite=a.overwrite, wall_time_limit_s=wall_time,
                  hang_timeout_s=hang_timeout, show_progress=not a.quiet)
    print(f"finished: {s['n_grains_discharged']} of {s['n_grains_inserted']} grains discharged "
          f"({s['end_reason']}), initial flow rate {_fmt(s.get('initial_flow_rate_grains_per_s'))} grains/s, "
          f"peak {_fmt(s.get('peak_flow_rate_grains_per_s'))} grains/s; wall {s['wall_time_s']:.1f} s → {a.output}")
    return 0


def _fmt(x) -> str:
    return "n/a" if x is None else f"{x:.4g}"


def _cmd_render(a: argparse.Namespace) -> int:
    from .engines import render_inputs
    from .rundir import MARKER
    from .runner import ranks_option, scene_for_engine
    from .scene import load_scene
    from .cost import print_estimate

    ranks = ranks_option(a.np)
    scene = scene_for_engine(load_scene(a.scene), a.engine)
    out = Path(a.output)
    r = render_inputs(scene, out, ranks=ranks, overwrite=a.overwrite)
    written = sorted(p.name + "/" * p.is_dir() for p in out.iterdir() if p.name != MARKER)
    print(f"{scene.engine} input in {out}: {', '.join(written)}")
    g, c, t, s = r.grains, r.contact, r.time, r.silo
    print(f"grains: {g.count} {g.shape}s, d = {g.diameter_m * 1e3:.4g} mm, L = {g.length_m * 1e3:.4g} mm "
          f"(L/d = {g.aspect_ratio:.4g}), d* = {g.d_star_m * 1e3:.4g} mm, m_p = {g.mass_kg * 1e6:.4g} mg")
    print(f"silo: D_silo = {s.diameter_m * 1e3:.4g} mm, D = {s.orifice_diameter_m * 1e3:.4g} mm "
          f"(D/d* = {s.D_over_d_star:.4g}, D_silo/D = {s.Dsilo_over_D:.4g}), "
          f"wall height {s.height_m * 1e3:.4g} mm")
    print(f"contact: kn = {c.kn_N_per_m:.4g} N/m, kt = {c.kt_N_per_m:.4g} N/m, gamman = "
          f"{c.gamman_grain_grain_per_s:.4g} (grain–grain) / {c.gamman_grain_wall_per_s:.4g} (grain–wall) 1/s, "
          f"μ = {c.friction:g} / {c.wall_friction:g}")
    print(f"time: t_c = {t.contact_time_s * 1e6:.4g} µs, dt = {t.dt_s * 1e6:.4g} µs; fill ≈ "
          f"{g.fill_height_estimate_m * 1e3:.4g} mm; m_Dsilo ≈ {r.m_Dsilo_estimate_kg * 1e3:.4g} g, "
          f"W_Dsilo ≈ {r.W_Dsilo_estimate_N:.4g} N")
    print_estimate(scene, scene.engine, ranks)
    return 0


def _cmd_doctor(a: argparse.Namespace) -> int:
    from .engines import doctor

    report = doctor.report()
    if a.json:
        print(json.dumps(report, indent=1))
    else:
        doctor.print_report(report)
    return 0


def _cmd_parse(a: argparse.Namespace) -> int:
    from . import io
    from .io.frame_progress import FrameProgress
    from .rundir import DUMP_DIR, TRAJECTORY

    paths = [Path(p) for p in a.paths]
    if len(paths) == 1 and paths[0].is_dir():
        if a.output:
            raise InputError(f"-o: not used with a run directory (writes RUN_DIR/{TRAJECTORY})")
        out = io.convert_run(paths[0], on_frame=FrameProgress("parse", sorted((paths[0] / DUMP_DIR).glob("*.dump"))))
    else:
        from .importer.cli import dump_options, dump_paths

        if not a.output:
            raise InputError("-o FILE.h5 is required when converting loose dump files")
        paths, contacts = dump_paths("parse", paths, a.contacts)
        out = io.convert_dumps(paths, Path(a.output), contact_paths=contacts, options=dump_options(a),
                               on_frame=FrameProgress("parse", paths))
    print(f"wrote {out}")
    return 0


def _run_dir(verb: str, path: str, needs: str, hint: str) -> Path:
    """``path`` as a run directory that holds ``needs`` (InputError naming it otherwise)."""
    run = Path(path)
    if not run.is_dir():
        raise InputError(f"{verb}: {run} is not a run directory")
    if not os.path.lexists(run / needs):
        raise InputError(f"{verb}: {run} has no {needs} ({hint})")
    return run


def _cmd_report(a: argparse.Namespace) -> int:
    from . import plots
    from .rundir import DISCHARGE_CSV, PLOT_DIR

    from .styles import parse_formats

    formats = parse_formats(a.format)
    dirs = [_run_dir("report", d, DISCHARGE_CSV, "not a finished run") for d in a.run_dirs]
    out = Path(a.output) if a.output else (dirs[0] / PLOT_DIR if len(dirs) == 1 else Path("report"))
    if out.exists() and not out.is_dir():
        raise InputError(f"-o {out}: exists and is not a directory")
    files = plots.report(dirs, out, formats=formats, units=a.units)
    for f in files:
        print(f"wrote {f}")
    return 0


def _cmd_fields(a: argparse.Namespace) -> int:
    from cg.run_fields import compute_run_fields

    from .rundir import FIELDS_H5, TRAJECTORY

    run_dir = len(a.paths) == 1 and Path(a.paths[0]).is_dir()
    if not run_dir:
        return _fields_of_dumps(a)
    from .importer.cli import given_dump_options

    dump_only = given_dump_options(a) + [opt for opt, v in (("--bounds", a.bounds), ("--axis", a.axis))
                                         if v is not None]
    if dump_only:
        raise InputError(f"fields: {dump_only[0]} applies to dump files, not to a run directory (its trajectory.h5 "
                         "already holds SI masses and times)")
    run = _run_dir("fields", a.paths[0], TRAJECTORY, f"run 'silowf parse {a.paths[0]}' first")
    h5 = Path(a.output) if a.output else run / FIELDS_H5
    if a.output:
        if not h5.parent.is_dir():
            raise InputError(f"-o {h5}: {h5.parent} is not a directory")
        if h5.suffix == ".nc":
            raise InputError(f"-o {h5}: give the .h5 file name; --format netcdf writes the .nc beside it")
    for target in (h5, h5.with_suffix(".xdmf")) + ((h5.with_suffix(".nc"),) if a.format == "netcdf" else ()):
        if os.path.lexists(target) and not _is_fields_output(target):
            raise InputError(f"-o {h5}: {target} exists and is not a fields file silowf wrote; choose another "
                             "name (nothing was written)")
    out = compute_run_fields(run, out=a.output, grid=a.grid, width=a.width, spacing=a.spacing,
                             kernel=a.kernel, times=a.times)
    print(f"wrote {out}")
    if a.format == "netcdf":
        from cg.netcdf import write_netcdf

        print(f"wrote {write_netcdf(out)}")
    return 0


def _fields_of_dumps(a: argparse.Namespace) -> int:
    """``silowf fields DUMP… -o OUT.h5``: fields straight from dumps silowf did not write."""
    from .importer.cli import dump_options, dump_paths
    from .importer.dump_fields import GridSpec, compute_dump_fields

    if len(a.paths) == 1 and not os.path.lexists(a.paths[0]):
        raise InputError(f"fields: {a.paths[0]} is not a run directory nor a dump file (no such path)")
    dumps, contacts = dump_paths("fields", a.paths, a.contacts)
    if not a.output:
        raise InputError("fields: -o OUT.h5 is required with dump files")
    h5 = Path(a.output)
    if not h5.parent.is_dir():
        raise InputError(f"-o {h5}: {h5.parent} is not a directory")
    for target in (h5, h5.with_suffix(".xdmf")) + ((h5.with_suffix(".nc"),) if a.format == "netcdf" else ()):
        if os.path.lexists(target) and not _is_fields_output(target):
            raise InputError(f"-o {h5}: {target} exists and is not a fields file silowf wrote; choose another "
                             "name (nothing was written)")
    spec = GridSpec(a.grid, a.bounds, a.axis, a.width, a.spacing)
    out = compute_dump_fields(dumps, h5, spec, contacts=contacts, options=dump_options(a), times=a.times,
                              kernel=a.kernel)
    print(f"wrote {out}")
    if a.format == "netcdf":
        from cg.netcdf import write_netcdf

        print(f"wrote {write_netcdf(out)}")
    return 0


def _is_fields_output(path: Path) -> bool:
    """True for a regular file silowf's ``fields`` wrote (HDF5 or netCDF with its format attribute, or the
    XDMF index naming it), so that rerunning ``fields`` may replace it and nothing else."""
    from cg.fields import FORMAT
    from cg.netcdf import SOURCE

    if path.is_symlink() or not path.is_file():
        return False
    if path.suffix == ".xdmf":
        return path.with_suffix(".h5").is_file() and path.with_suffix(".h5").name in path.read_text(errors="replace")
    try:
        import h5py

        with h5py.File(path, "r") as f:
            return f.attrs.get("format") == FORMAT or f.attrs.get("source") == SOURCE
    except (OSError, ValueError):
        return False


def _times_s(text: str) -> list[float]:
    """argparse type of --times: comma-separated finite times [s]."""
    try:
        times = [float(x) for x in text.split(",")]
    except ValueError:
        times = []
    if not times or not all(math.isfinite(t) for t in times):
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated finite times in s "
                                         "(e.g. 0.5,1.0)")
    return times


class _Parser(argparse.ArgumentParser):
    """Usage errors as InputError: one ``silowf: error:`` line naming the verb and option, exit status 2.

    Sub-parsers are made with the parent's class, so every verb answers the same way."""

    def error(self, message: str):
        verb = self.prog.removeprefix("silowf").strip()
        raise InputError(f"{verb + ': ' if verb else ''}{message} (see '{self.prog} --help')")


def _scene_target(p: argparse.ArgumentParser, folder: str, ranks: str) -> None:
    """What ``run`` and ``render`` both take: the scene, the ``folder`` directory they write (``-o``), the engine,
    the ranks (``--np``, described by ``ranks``) and ``--overwrite``."""
    p.add_argument("scene")
    p.add_argument("-o", "--output", required=True, help=f"{folder} directory")
    p.add_argument("--engine", help="override the scene's engine: liggghts, lammps or reference")
    p.add_argument("--np", default="1", help=f"{ranks}, 1–256 (default 1)")
    p.add_argument("--overwrite", action="store_true",
                   help=f"replace a {folder} directory silowf wrote (only its own files; refused if others are there)")


def build_parser() -> argparse.ArgumentParser:
    from .importer.cli import add_dump_options
    from .importer.dump_fields import parse_axis, parse_bounds

    p = _Parser(prog="silowf", description="DEM studies of silo discharge")
    p.add_argument("--version", action="version", version=f"silowf {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run a scene into a run directory")
    _scene_target(r, "run", "MPI ranks (threads for the reference engine)")
    r.add_argument("--wall-time", default=None, help="stop after this many wall seconds (> 0; default: no limit)")
    r.add_argument("--hang-timeout", default="600",
                   help="stop if the engine prints nothing for this many seconds (> 0; default 600)")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    r.set_defaults(func=_cmd_run)

    d = sub.add_parser("render", help="write the scene's engine's input only (LIGGGHTS: the deck and meshes)",
                       description="The scene's engine (or --engine's) writes the input a run would start from, "
                                   "and the derived values are printed. LIGGGHTS: in.silo and meshes/*.stl; "
                                   "LAMMPS: in.silo, lammps_plan.json (and rod.mol for rods); each also "
                                   "scene.resolved.json and dumps/. The reference engine reads no deck: it "
                                   "writes only its resolved parameters (scene.resolved.json, with the contact "
                                   "model and threads under 'deck') and dumps/.")
    _scene_target(d, "deck", "MPI ranks the input is written for")
    d.set_defaults(func=_cmd_render)

    doc = sub.add_parser("doctor", help="engines found, versions and compiled styles")
    doc.add_argument("--json", action="store_true")
    doc.set_defaults(func=_cmd_doctor)

    pa = sub.add_parser("parse", help="dumps → HDF5 (RUN_DIR, or DUMP… -o FILE.h5)")
    pa.add_argument("paths", nargs="+")
    pa.add_argument("-o", "--output")
    add_dump_options(pa)
    pa.set_defaults(func=_cmd_parse)

    rep = sub.add_parser("report", help="discharge figures for one or several runs")
    rep.add_argument("run_dirs", nargs="+")
    rep.add_argument("-o", "--output")
    rep.add_argument("--format", default="png", help="figure formats, comma-separated: png, pdf, svg (default png)")
    rep.add_argument("--units", choices=["dstar", "m"], default="dstar",
                     help="lengths of the fields figure (runs with fields.h5): d* (default) or metres")
    rep.set_defaults(func=_cmd_report)

    f = sub.add_parser("fields", help="coarse-grained fields of a run (RUN_DIR) or of dumps (DUMP… -o OUT.h5)")
    f.add_argument("paths", nargs="+", metavar="RUN_DIR|DUMP")
    f.add_argument("-o", "--output")
    f.add_argument("--bounds", type=parse_bounds, default=None, help="dumps: grid box x0,x1,y0,y1,z0,z1 in m "
                   "(default: the grains' extent plus the kernel cutoff)")
    f.add_argument("--axis", type=parse_axis, default=None, help="dumps, --grid rz: X,Y in m of the vertical "
                   "axis (default: the centre of the xy bounds)")
    add_dump_options(f)
    f.add_argument("--grid", choices=["rz", "xyz"], default="rz")
    f.add_argument("--width", type=positive("length", "m"), default=None, help="kernel width w in m (default L/4)")
    f.add_argument("--spacing", type=positive("length", "m"), default=None, help="grid spacing in m (default w/2)")
    f.add_argument("--kernel", default="gaussian", choices=["gaussian", "shifted_gaussian", "lucy"])
    f.add_argument("--times", type=_times_s, default=None, help="comma-separated times in s (default: "
                   "snapshots where the bed falls to 80/60/40/20 %% of its initial height)")
    f.add_argument("--format", choices=["h5", "netcdf"], default="h5",
                   help="h5: fields.h5 + .xdmf (default); netcdf: also a CF-1.8 netCDF file beside it (.nc)")
    f.set_defaults(func=_cmd_fields)

    from .accuracy import register as register_accuracy
    from .campaign.cli import register as register_campaign
    from .validate import register as register_validate

    from .engines.cli import register as register_engines
    from .examples import register as register_examples
    from .export.cli import register as register_export
    from .importer.cli import register as register_import

    register_campaign(sub)
    register_validate(sub)
    register_accuracy(sub)
    register_engines(sub)
    register_examples(sub)
    register_export(sub)
    register_import(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        return args.func(args)
    except SilowfError as e:
        print(f"silowf: error: {e}", file=sys.stderr)
        return e.exit_status
    except KeyboardInterrupt:
        print("silowf: interrupted", file=sys.stderr)
        return 4
    except OSError as e:  # disk full, permissions: the run (if any) is marked failed
        where = f"{e.filename}: " if e.filename else ""
        print(f"silowf: error: {where}{e.strerror or e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
