"""Running an engine as a child process: streamed output, wall-time and hang limits, clean kills.

No shell is involved: argv goes straight to ``subprocess.Popen``. The child gets its own process group so
that an MPI launcher and all its ranks die together, and (Linux) SIGTERM when this process dies, even by
SIGKILL, so that no engine outlives the silowf that started it. An exception here (e.g. the disk is full
and the log cannot be written) stops the engine at once and is raised naming the log file.
"""

from __future__ import annotations

import ctypes
import os
import selectors
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Callable

from .atomic import naming

#: ``prctl`` option (linux/prctl.h): signal sent to this process when its parent dies.
PR_SET_PDEATHSIG = 1


@dataclass
class ProcessResult:
    """How the child ended. ``reason`` is 'exited', 'wall_time', 'hang' or 'signal'."""

    returncode: int | None
    reason: str
    wall_time_s: float
    cpu_time_s: float


def run_probe(argv: list[str], timeout_s: float = 60.0,
              env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    """Run an engine's help/version probe (output captured as text) in a fresh temporary folder, removed
    afterwards, so that whatever it writes (``log.liggghts``, ``log.lammps``) lands nowhere else."""
    with tempfile.TemporaryDirectory(prefix="silowf-probe-") as cwd:
        return subprocess.run(argv, cwd=cwd, capture_output=True, text=True, errors="replace",
                              timeout=timeout_s, stdin=subprocess.DEVNULL, env=env)


def _kill_group(proc: subprocess.Popen[bytes], grace_s: float = 5.0) -> None:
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


def _die_with_this_process() -> Callable[[], None] | None:
    """``preexec_fn`` for a child that gets SIGTERM when this process dies (Linux; None elsewhere)."""
    if not sys.platform.startswith("linux"):
        return None
    prctl = ctypes.CDLL(None, use_errno=True).prctl  # resolved here: the child only calls it
    parent = os.getpid()

    def arm() -> None:
        prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
        if os.getppid() != parent:  # the parent died before prctl took effect
            os.kill(os.getpid(), signal.SIGTERM)

    return arm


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

    def _on_signal(signum: int, _frame: FrameType | None) -> None:
        stop_signal.append(signum)

    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    in_main = True
    try:
        for s in old:
            signal.signal(s, _on_signal)
    except ValueError:  # not in the main thread (e.g. a campaign worker thread)
        in_main = False
    reason = "exited"
    with naming(log_path), open(log_path, "w", encoding="utf-8", errors="replace") as log:
        proc = subprocess.Popen(argv, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True, env=env,
                                preexec_fn=_die_with_this_process())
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
        except BaseException:
            _kill_group(proc)  # at once: no grace for an engine whose output can no longer be kept
            raise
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
