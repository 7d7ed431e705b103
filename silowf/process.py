"""Running an engine as a child process: streamed output, wall-time and hang limits, clean kills.

No shell is involved: argv goes straight to ``subprocess.Popen``. The child gets its own process group so
that an MPI launcher and all its ranks die together.
"""

from __future__ import annotations

import os
import selectors
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable


@dataclass
class ProcessResult:
    """How the child ended. ``reason`` is 'exited', 'wall_time', 'hang' or 'signal'."""

    returncode: int | None
    reason: str
    wall_time_s: float
    cpu_time_s: float


def _kill_group(proc: subprocess.Popen, grace_s: float = 5.0) -> None:
    try:
        pgid = os.getpgid(proc.pid)
    except ProcessLookupError:
        return
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(pgid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=grace_s)
            return
        except subprocess.TimeoutExpired:
            continue


def run_streaming(argv: list[str], cwd: Path, log_path: Path, on_line: Callable[[str], None],
                  wall_time_limit_s: float | None = None, hang_timeout_s: float | None = None,
                  env: dict[str, str] | None = None) -> ProcessResult:
    """Run argv in cwd; every output line goes to ``log_path`` and to ``on_line``.

    The child is killed (whole process group) when it exceeds ``wall_time_limit_s``, prints nothing for
    ``hang_timeout_s``, or when this process receives SIGINT/SIGTERM (then ``reason`` = 'signal').
    """
    t0 = time.monotonic()
    c0 = os.times()
    stop_signal: list[int] = []

    def _on_signal(signum, _frame):
        stop_signal.append(signum)

    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    in_main = True
    try:
        for s in old:
            signal.signal(s, _on_signal)
    except ValueError:  # not in the main thread (e.g. a campaign worker thread)
        in_main = False
    reason = "exited"
    with open(log_path, "w", encoding="utf-8", errors="replace") as log:
        proc = subprocess.Popen(argv, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True, env=env)
        assert proc.stdout is not None
        sel = selectors.DefaultSelector()
        sel.register(proc.stdout, selectors.EVENT_READ)
        buf = b""
        last_output = time.monotonic()
        try:
            while True:
                if stop_signal:
                    reason = "signal"
                    break
                now = time.monotonic()
                if wall_time_limit_s is not None and now - t0 > wall_time_limit_s:
                    reason = "wall_time"
                    break
                if hang_timeout_s is not None and now - last_output > hang_timeout_s:
                    reason = "hang"
                    break
                events = sel.select(timeout=0.25)
                if not events:
                    if proc.poll() is not None:
                        break
                    continue
                chunk = os.read(proc.stdout.fileno(), 65536)
                if not chunk:
                    break
                last_output = time.monotonic()
                buf += chunk
                *lines, buf = buf.split(b"\n")
                for raw in lines:
                    line = raw.decode("utf-8", errors="replace").rstrip("\r")
                    log.write(line + "\n")
                    on_line(line)
                log.flush()
            if buf:
                line = buf.decode("utf-8", errors="replace")
                log.write(line + "\n")
                on_line(line)
        finally:
            sel.close()
            if reason != "exited" or proc.poll() is None:
                if reason == "exited":
                    try:
                        proc.wait(timeout=30)
                    except subprocess.TimeoutExpired:
                        reason = "hang"
                if reason != "exited":
                    _kill_group(proc)
            proc.wait()
            proc.stdout.close()
            if in_main:
                for s, h in old.items():
                    signal.signal(s, h)
    c1 = os.times()
    cpu = (c1.children_user - c0.children_user) + (c1.children_system - c0.children_system)
    return ProcessResult(returncode=proc.returncode, reason=reason, wall_time_s=time.monotonic() - t0,
                         cpu_time_s=cpu)
