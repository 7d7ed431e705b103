"""Progress lines of long dump reads (``parse``, ``fields``, ``import``): files and frames done, rate, ETA.

Nothing is printed for a job that ends within ``delay_s`` (2 s) or reads less than ``min_bytes``
(8 MB: seconds only on a loaded machine); after that one line every
``interval_s`` on stderr: ``parse: file 2/5, 140 frames, 310 MB of 800 MB, 95 MB/s, ETA 5 s``.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Sequence, TextIO

__all__ = ["FrameProgress"]


class FrameProgress:
    """Callable with each frame read (``frame.path``, ``frame.offset``: bytes into its file)."""

    def __init__(self, verb: str, paths: Sequence[Path], stream: TextIO | None = None,
                 delay_s: float = 2.0, interval_s: float = 2.0, min_bytes: int = 8 << 20):
        self.verb = verb
        self.paths = [str(p) for p in paths]
        self.sizes = [os.path.getsize(p) for p in self.paths]
        self.total = max(1, sum(self.sizes))
        self.stream = stream if stream is not None else sys.stderr
        self.delay_s, self.interval_s = delay_s, interval_s
        self.t0 = time.monotonic()
        self.next_t = self.t0 + delay_s if self.total >= min_bytes else float("inf")
        self.frames = 0
        self.lines = 0
        self.origin: tuple[float, int] | None = None  # (monotonic s, bytes done) at the first frame

    def __call__(self, frame) -> None:
        self.frames += 1
        now = time.monotonic()
        k = self.paths.index(str(frame.path)) if str(frame.path) in self.paths else 0
        done = sum(self.sizes[:k]) + int(frame.offset)
        if self.origin is None:
            # the rate counts from the first frame: opening the files and importing the readers is no rate
            self.origin = (now, done)
        if now < self.next_t:
            return
        self.next_t = now + self.interval_s
        rate = (done - self.origin[1]) / (now - self.origin[0]) if now > self.origin[0] else 0.0
        speed = f"{rate / 1e6:.0f} MB/s, ETA {(self.total - done) / rate:.0f} s" if rate > 0 else "– MB/s, ETA n/a"
        self.stream.write(f"{self.verb}: file {k + 1}/{len(self.paths)}, {self.frames} frames, "
                          f"{done / 1e6:.0f} MB of {self.total / 1e6:.0f} MB, {speed}\n")
        self.stream.flush()
        self.lines += 1


class CountProgress:
    """Progress of ``total`` items of work (frames coarse-grained): ``fields: frame 120/400, 12 frames/s,
    ETA 23 s`` on stderr after ``delay_s``, then every ``interval_s``, when the whole job is expected
    to take ``min_total_s`` (10 s) or more; call :meth:`step` before each item."""

    def __init__(self, verb: str, what: str, total: int, stream: TextIO | None = None,
                 delay_s: float = 2.0, interval_s: float = 2.0, min_total_s: float = 10.0):
        self.min_total_s = min_total_s
        self.verb, self.what, self.total = verb, what, int(total)
        self.stream = stream if stream is not None else sys.stderr
        self.interval_s = interval_s
        self.t0 = time.monotonic()
        self.next_t = self.t0 + delay_s
        self.done = 0

    def step(self) -> None:
        self.done += 1
        now = time.monotonic()
        if now < self.next_t:
            return
        rate = self.done / max(now - self.t0, 1e-9)
        if self.done < self.total and self.total / rate < self.min_total_s:
            return  # a short job: no lines
        self.next_t = now + self.interval_s
        self.stream.write(f"{self.verb}: {self.what} {self.done}/{self.total}, {rate:.3g} {self.what}s/s, "
                          f"ETA {(self.total - self.done) / rate:.0f} s\n")
        self.stream.flush()
