"""Progress of a running deck, read from the engine's screen output, and its display.

The deck prints ``SILOWF_PHASE <name>`` at each phase and a thermo row ``step time atoms ke m_out``
every chunk; ERROR lines are kept so that a failure can quote the engine's own words.
"""

from __future__ import annotations

import re
import sys
import time
from dataclasses import dataclass, field
from typing import TextIO

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_THERMO = re.compile(rf"^\s*(\d+)\s+({_NUM})\s+(\d+)\s+({_NUM})\s+({_NUM})\s*$")
_KV = re.compile(r"(\w+)=(\S+)")


@dataclass
class RunProgress:
    """What the engine has reported so far (SI units)."""

    atoms_per_grain: int
    grain_mass_kg: float
    n_grains_total: int
    phase: str = "starting"
    sim_time_s: float = 0.0
    step: int = 0
    atoms: int = 0
    discharged_mass_kg: float = 0.0
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    events: dict[str, dict[str, str]] = field(default_factory=dict)
    phase_times: dict[str, float] = field(default_factory=dict)
    _rate_ref: tuple[float, float] | None = None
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
                self._rate_ref = (self.sim_time_s, self.discharged_mass_kg)
            return True
        if s.startswith("SILOWF_"):
            name = s.split()[0][len("SILOWF_"):].lower()
            self.events[name] = dict(_KV.findall(s))
            return True
        m = _THERMO.match(line)
        if m:
            self.step = int(m.group(1))
            self.sim_time_s = float(m.group(2))
            self.atoms = int(m.group(3))
            self.discharged_mass_kg = float(m.group(5))
            return True
        return False

    def eta_s(self, wall_elapsed_s: float, wall_at_discharge_s: float | None) -> float | None:
        """Wall-clock seconds left, from the discharge rate so far (None before it is known)."""
        if self.phase != "discharge" or self._rate_ref is None or wall_at_discharge_s is None:
            return None
        t_ref, m_ref = self._rate_ref
        dm, dt_sim = self.discharged_mass_kg - m_ref, self.sim_time_s - t_ref
        wall = wall_elapsed_s - wall_at_discharge_s
        if dm <= 0 or dt_sim <= 0 or wall <= 0:
            return None
        mass_left = self.grains_in_silo * self.grain_mass_kg
        sim_left = mass_left / (dm / dt_sim)
        return sim_left * wall / dt_sim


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
        self._wall_discharge: float | None = None

    def update(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        elapsed = now - self.t0
        if self.p.phase == "discharge" and self._wall_discharge is None:
            self._wall_discharge = elapsed
        phase_changed = self.p.phase != self._last_phase
        if not (force or phase_changed or now - self._last >= self.interval_s):
            return
        self._last, self._last_phase = now, self.p.phase
        eta = self.p.eta_s(elapsed, self._wall_discharge)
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
