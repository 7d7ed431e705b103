"""argparse types for numbers with units: a bad value is one usage error (exit 2) naming what is allowed."""

from __future__ import annotations

import argparse
import math
from typing import Callable


def positive(what: str, unit: str) -> Callable[[str], float]:
    """The type of an option taking a finite ``what`` > 0 in ``unit``."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = math.nan
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"{text!r}: expected a finite {what} > 0 in {unit}")
        return v
    return parse


def finite(what: str, unit: str) -> Callable[[str], float]:
    """The type of an option taking any finite ``what`` in ``unit``."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = math.nan
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{text!r}: expected a finite {what} in {unit}")
        return v
    return parse
