"""``silowf`` command line. Exit status: 0 ok, 2 bad input, 3 engine failure, 4 interrupted, 1 other."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import __version__
from .errors import InputError, SilowfError


def _cmd_run(a: argparse.Namespace) -> int:
    from .runner import check_engine, run_scene
    from .scene import load_scene
    from .cost import print_estimate

    scene = load_scene(a.scene)
    check_engine(scene, a.engine or scene.engine, a.np)
    print_estimate(scene, a.engine or scene.engine, a.np)
    s = run_scene(scene, a.output, engine=a.engine, ranks=a.np, overwrite=a.overwrite,
                  wall_time_limit_s=a.wall_time, hang_timeout_s=a.hang_timeout,
                  show_progress=not a.quiet)
    print(f"finished: {s['n_grains_discharged']} of {s['n_grains_inserted']} grains discharged "
          f"({s['end_reason']}), initial flow rate {_fmt(s.get('initial_flow_rate_grains_per_s'))} grains/s, "
          f"peak {_fmt(s.get('peak_flow_rate_grains_per_s'))} grains/s; wall {s['wall_time_s']:.1f} s → {a.output}")
    return 0


def _fmt(x) -> str:
    return "n/a" if x is None else f"{x:.4g}"


def _cmd_render(a: argparse.Namespace) -> int:
    from .render import render_deck
    from .scene import load_scene
    from .cost import print_estimate

    scene = load_scene(a.scene)
    out = Path(a.output)
    if out.exists() and any(out.iterdir()) and not a.overwrite:
        raise InputError(f"-o {out}: directory exists and is not empty; choose another or pass --overwrite")
    if scene.grains.representation != "multisphere" and scene.grains.shape == "rod":
        from .engines.liggghts import check_scene_supported
        check_scene_supported(scene.grains.shape, scene.grains.representation)
    plan = render_deck(scene, out, ranks=a.np)
    r = plan.resolved
    g, c, t, s = r["grains"], r["contact"], r["time"], r["silo"]
    print(f"deck: {plan.deck}")
    print(f"grains: {g['count']} {g['shape']}s, d = {g['diameter_m'] * 1e3:.4g} mm, L = {g['length_m'] * 1e3:.4g} mm "
          f"(L/d = {g['aspect_ratio']:.4g}), d* = {g['d_star_m'] * 1e3:.4g} mm, m_p = {g['mass_kg'] * 1e6:.4g} mg")
    print(f"silo: D_silo = {s['diameter_m'] * 1e3:.4g} mm, D = {s['orifice_diameter_m'] * 1e3:.4g} mm "
          f"(D/d* = {s['D_over_d_star']:.4g}, D_silo/D = {s['Dsilo_over_D']:.4g}), wall height {s['height_m'] * 1e3:.4g} mm")
    print(f"contact: kn = {c['kn_N_per_m']:.4g} N/m, kt = {c['kt_N_per_m']:.4g} N/m, gamman = "
          f"{c['gamman_grain_grain_per_s']:.4g} (grain–grain) / {c['gamman_grain_wall_per_s']:.4g} (grain–wall) 1/s, "
          f"μ = {c['friction']:g} / {c['wall_friction']:g}")
    print(f"time: t_c = {t['contact_time_s'] * 1e6:.4g} µs, dt = {t['dt_s'] * 1e6:.4g} µs; fill ≈ "
          f"{g['fill_height_estimate_m'] * 1e3:.4g} mm; m_Dsilo ≈ {r['m_Dsilo_estimate_kg'] * 1e3:.4g} g, "
          f"W_Dsilo ≈ {r['W_Dsilo_estimate_N']:.4g} N")
    print_estimate(scene, scene.engine, a.np)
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

    paths = [Path(p) for p in a.paths]
    if len(paths) == 1 and paths[0].is_dir():
        if a.output:
            raise InputError("-o: not used with a run directory (writes RUN_DIR/trajectory.h5)")
        out = io.convert_run(paths[0])
    else:
        if not a.output:
            raise InputError("-o FILE.h5 is required when converting loose dump files")
        missing = [str(p) for p in paths if not p.is_file()]
        if missing:
            raise InputError(f"parse: no such file: {', '.join(missing)}")
        out = io.convert_dumps(paths, Path(a.output))
    print(f"wrote {out}")
    return 0


def _cmd_report(a: argparse.Namespace) -> int:
    from . import plots

    dirs = [Path(p) for p in a.run_dirs]
    for d in dirs:
        if not (d / "discharge.csv").is_file():
            raise InputError(f"report: {d} has no discharge.csv (not a finished run)")
    out = Path(a.output) if a.output else (dirs[0] / "plots" if len(dirs) == 1 else Path("report"))
    files = plots.report(dirs, out)
    for f in files:
        print(f"wrote {f}")
    return 0


def _cmd_fields(a: argparse.Namespace) -> int:
    from cg.run_fields import compute_run_fields

    run = Path(a.run_dir)
    if not (run / "trajectory.h5").is_file():
        raise InputError(f"fields: {run} has no trajectory.h5 (run 'silowf parse {run}' first)")
    times = [float(x) for x in a.times.split(",")] if a.times else None
    out = compute_run_fields(run, out=a.output, grid=a.grid, width=a.width, kernel=a.kernel, times=times)
    print(f"wrote {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="silowf", description="DEM studies of silo discharge")
    p.add_argument("--version", action="version", version=f"silowf {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run a scene into a run directory")
    r.add_argument("scene")
    r.add_argument("-o", "--output", required=True, help="run directory")
    r.add_argument("--engine", choices=["liggghts", "lammps", "reference"], help="override the scene's engine")
    r.add_argument("--np", type=int, default=1, help="MPI ranks (default 1)")
    r.add_argument("--overwrite", action="store_true", help="replace an existing run directory")
    r.add_argument("--wall-time", type=float, default=None, help="stop after this many wall seconds")
    r.add_argument("--hang-timeout", type=float, default=600.0,
                   help="stop if the engine prints nothing for this many seconds (default 600)")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    r.set_defaults(func=_cmd_run)

    d = sub.add_parser("render", help="write the deck and meshes only")
    d.add_argument("scene")
    d.add_argument("-o", "--output", required=True, help="deck directory")
    d.add_argument("--np", type=int, default=1)
    d.add_argument("--overwrite", action="store_true")
    d.set_defaults(func=_cmd_render)

    doc = sub.add_parser("doctor", help="engines found, versions and compiled styles")
    doc.add_argument("--json", action="store_true")
    doc.set_defaults(func=_cmd_doctor)

    pa = sub.add_parser("parse", help="dumps → HDF5 (RUN_DIR, or DUMP… -o FILE.h5)")
    pa.add_argument("paths", nargs="+")
    pa.add_argument("-o", "--output")
    pa.set_defaults(func=_cmd_parse)

    rep = sub.add_parser("report", help="discharge figures for one or several runs")
    rep.add_argument("run_dirs", nargs="+")
    rep.add_argument("-o", "--output")
    rep.set_defaults(func=_cmd_report)

    f = sub.add_parser("fields", help="coarse-grained fields of a run")
    f.add_argument("run_dir")
    f.add_argument("-o", "--output")
    f.add_argument("--grid", choices=["rz", "xyz"], default="rz")
    f.add_argument("--width", type=float, default=None, help="kernel width w in m (default L/4)")
    f.add_argument("--kernel", default="gaussian", choices=["gaussian", "shifted_gaussian", "lucy"])
    f.add_argument("--times", default=None, help="comma-separated times in s (default: snapshots at "
                   "80/60/40/20 %% of the initial bed height)")
    f.set_defaults(func=_cmd_fields)

    from .accuracy import register as register_accuracy
    from .campaign.cli import register as register_campaign
    from .validate import register as register_validate

    from .engines.cli import register as register_engines

    register_campaign(sub)
    register_validate(sub)
    register_accuracy(sub)
    register_engines(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except SilowfError as e:
        print(f"silowf: error: {e}", file=sys.stderr)
        return e.exit_status
    except KeyboardInterrupt:
        print("silowf: interrupted", file=sys.stderr)
        return 4
    except OSError as e:  # disk full, permissions: the run (if any) is marked failed
        where = f"{e.filename}: " if e.filename else ""
        print(f"silowf: error: cannot write {where}{e.strerror or e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
