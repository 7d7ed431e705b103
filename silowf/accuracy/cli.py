"""The command line of the study: ``silowf bench accuracy`` and ``benchmarks/accuracy_cost.py``."""

from __future__ import annotations

import argparse
import sys

from ..errors import InputError
from .config import AXES, METRICS
from .recommend import parse_budget
from .workflow import study

def _cmd(a: argparse.Namespace) -> int:
    axes = [x.strip() for x in a.axes.split(",") if x.strip()] if a.axes else None
    cmd = "silowf bench accuracy " + " ".join(sys.argv[3:]) if len(sys.argv) > 2 else None
    study(quick=a.quick, out=a.output, axes=axes, budget=parse_budget(a.budget), metric=a.metric,
          max_parallel=a.max_parallel, dry_run=a.dry_run, quiet=a.quiet, command=cmd)
    return 0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quick", action="store_true", help="a few minutes: tiny fill, few points, 2 seeds")
    p.add_argument("-o", "--output", default=None, help="output folder (default runs/accuracy-default|quick)")
    p.add_argument("--axes", default=None, help=f"comma-separated subset of {','.join(AXES)}")
    p.add_argument("--budget", default="5%", help="error budget for the recommendation (default 5%%)")
    p.add_argument("--metric", default="peak_flow", choices=[k for k, v in METRICS.items() if v[2] == "rel"])
    p.add_argument("--max-parallel", type=int, default=None, help="runs at once (default cores / ranks)")
    p.add_argument("--dry-run", action="store_true", help="print the cost estimate only")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=_cmd)


def register(subparsers) -> None:
    """Add the ``silowf bench`` verb and its ``accuracy`` command to the CLI's subparsers (a further
    benchmark becomes a second command of the ``bench`` parser made here)."""
    bench = subparsers.add_parser("bench", help="benchmarks: accuracy–cost map")
    bench_sub = bench.add_subparsers(dest="bench_command", required=True)
    add_arguments(bench_sub.add_parser("accuracy", help="measured accuracy–cost map"))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="benchmarks/accuracy_cost.py",
                                description=sys.modules[__package__].__doc__.split("\n")[0])
    add_arguments(p)
    a = p.parse_args(argv)
    try:
        return a.func(a)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
