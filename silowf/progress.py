"""Progress of a running deck, read from the engine's screen output, and its display.

The deck prints ``SILOWF_PHASE <name>`` at each phase and a thermo row ``step time atoms ke m_out``
every chunk; ERROR lines are kept so that a failure can quote the engine's own words.

The ETA is the planned simulated time still to run (:class:`silowf.cost.Plan`: settle, then the discharge
until the last exit plus the ``clog_time`` the deck waits with nothing leaving) over the rate of simulated
time measured in the last :data:`RATE_WINDOW_S` of wall time, that rate counted per grain in the box (plus
the engine's per-step overhead): a box that empties runs faster. It never says less than what the deck must
still run: ``clog_time`` after the last grain left. The time left is not taken from the grains left: the
residual heap of a flat-bottomed silo never leaves.
"""

from __future__ import annotations

import re
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, TextIO

if TYPE_CHECKING:
    from .cost import Plan

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_THERMO = re.compile(rf"^\s*(\d+)\s+({_NUM})\s+(\d+)\s+({_NUM})\s+({_NUM})\s*$")
_KV = re.compile(r"(\w+)=(\S+)")
#: wall seconds of stepping before an ETA is shown
MIN_RATE_SPAN_S = 3.0
#: wall seconds over which the rate of simulated time is measured for the ETA
RATE_WINDOW_S = 20.0


@dataclass
class RunProgress:
    """What the engine has reported so far (SI units)."""

    atoms_per_grain: int
    grain_mass_kg: float
    n_grains_total: int
    plan: Plan | None = None  #: the run's planned simulated time (no ETA without it)
    phase: str = "starting"
    sim_time_s: float = 0.0
    step: int = 0
    atoms: int = 0
    discharged_mass_kg: float = 0.0
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    events: dict[str, dict[str, str]] = field(default_factory=dict)
    phase_times: dict[str, float] = field(default_factory=dict)
    _open_s: float | None = None  #: simulated time the discharge began
    _last_exit_s: float | None = None  #: simulated time the discharged mass last grew
    _work: float = 0.0  #: Σ (grains in the box + per-step overhead) × simulated s so far
    _samples: deque = field(default_factory=deque)  #: (wall s, work) of recent updates
    _error_tail: int = 0

    @property
    def grains_in_silo(self) -> int:
        return self.atoms // max(1, self.atoms_per_grain)

    def feed(self, line: str) -> bool:
        """Update from one line of engine output; True if something visible changed."""
        s = line.strip()
        if s.startswith("ERROR"):
            self.errors.append(s)
            self._error_tail = 4
            return True
        if self._error_tail and line[:1].isspace() and s:
            # multi-line engine errors continue on indented lines
            self.errors[-1] += " " + s
            self._error_tail -= 1
            return False
        self._error_tail = 0
        if s.startswith("WARNING"):
            if s not in self.warnings:
                self.warnings.append(s)
            return False
        if s.startswith("SILOWF_PHASE"):
            self.phase = s.split()[1]
            self.phase_times[self.phase] = self.sim_time_s
            if self.phase == "discharge":
                self._open_s = self._last_exit_s = self.sim_time_s
            return True
        if s.startswith("SILOWF_"):
            name = s.split()[0][len("SILOWF_"):].lower()
            self.events[name] = dict(_KV.findall(s))
            return True
        m = _THERMO.match(line)
        if m:
            self.step = int(m.group(1))
            self._work += self._weight(self.grains_in_silo) * max(float(m.group(2)) - self.sim_time_s, 0.0)
            self.sim_time_s = float(m.group(2))
            self.atoms = int(m.group(3))
            if float(m.group(5)) > self.discharged_mass_kg:
                self._last_exit_s = self.sim_time_s
            self.discharged_mass_kg = float(m.group(5))
            return True
        return False

    def _weight(self, grains: float) -> float:
        return grains + (self.plan.step_overhead_grains if self.plan is not None else 0.0)

    def sample(self, wall_elapsed_s: float) -> None:
        """Note the work done by this wall time (for the rate of the ETA)."""
        self._samples.append((wall_elapsed_s, self._work))
        while len(self._samples) > 2 and wall_elapsed_s - self._samples[1][0] >= RATE_WINDOW_S:
            self._samples.popleft()

    def simulated_left_s(self) -> float | None:
        """Planned simulated seconds still to run (None without a plan)."""
        p = self.plan
        if p is None:
            return None
        t = self.sim_time_s
        if self._open_s is None:
            return max(p.settle_s - t, 0.0) + p.discharge_s
        since_open = t - self._open_s
        left = max(p.discharge_s - since_open, p.clog_time_s - (t - self._last_exit_s), 0.0)
        return min(left, max(p.max_discharge_s - since_open, 0.0))

    def work_left(self) -> float | None:
        """(grains + overhead) × simulated s still to run: :meth:`simulated_left_s`, the box emptying to the
        planned residual heap by the planned last exit."""
        left, p = self.simulated_left_s(), self.plan
        if left is None or p is None:
            return None
        n = self.grains_in_silo
        heap = min(p.residual_grains, n)
        if self._open_s is None:
            settle = max(p.settle_s - self.sim_time_s, 0.0)
            flow = min(p.last_exit_s, p.discharge_s)
            return self._weight(n) * settle + self._weight((n + heap) / 2) * flow + self._weight(heap) * (
                left - settle - flow)
        flow = min(max(p.last_exit_s - (self.sim_time_s - self._open_s), 0.0), left)
        return self._weight((n + heap) / 2) * flow + self._weight(heap) * (left - flow)

    def eta_s(self) -> float | None:
        """Wall seconds left: :meth:`work_left` over the work done per wall second recently (None before
        that rate is known)."""
        left = self.work_left()
        # the rate counts from the first sample with work done: the engine's start-up (reading the deck,
        # inserting the grains) is not a rate of stepping, and before MIN_RATE_SPAN_S it is noise
        stepping = [s for s in self._samples if s[1] > 0.0]
        if left is None or len(stepping) < 2:
            return None
        (w0, k0), (w1, k1) = stepping[0], stepping[-1]
        if w1 - w0 < MIN_RATE_SPAN_S or k1 <= k0:
            return None
        return left * (w1 - w0) / (k1 - k0)


class ProgressBar:
    """One status line: phase, simulated time, grains left, ETA. Redrawn in place on a terminal,
    printed every ``interval_s`` otherwise (logs, CI)."""

    def __init__(self, progress: RunProgress, stream: TextIO | None = None, enabled: bool = True,
                 interval_s: float | None = None):
        self.p = progress
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = self.stream.isatty() if enabled else False
        self.interval_s = interval_s if interval_s is not None else (0.2 if self.tty else 15.0)
        self.t0 = time.monotonic()
        self._last = 0.0
        self._last_phase = ""

    def update(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        elapsed = now - self.t0
        self.p.sample(elapsed)
        phase_changed = self.p.phase != self._last_phase
        if not (force or phase_changed or now - self._last >= self.interval_s):
            return
        self._last, self._last_phase = now, self.p.phase
        eta = self.p.eta_s()
        eta_txt = f"  ETA {eta:5.0f} s" if eta is not None else ""
        text = (f"[{self.p.phase:>9}] t = {self.p.sim_time_s:8.4f} s  grains in silo "
                f"{self.p.grains_in_silo:6d}/{self.p.n_grains_total}  discharged "
                f"{self.p.discharged_mass_kg * 1e3:8.2f} g  wall {elapsed:6.0f} s{eta_txt}")
        if self.tty:
            self.stream.write("\r" + text.ljust(110))
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            self.update(force=True)
            self.stream.write("\n")
            self.stream.flush()
