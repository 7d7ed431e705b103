"""The recommendation: the cheapest measured setting within an error budget, from the table only."""

from __future__ import annotations

import math

from ..errors import InputError
from .config import METRICS
from .report import fmt_value

def parse_budget(text: str) -> float:
    t = str(text).strip()
    try:
        v = float(t[:-1]) / 100.0 if t.endswith("%") else float(t)
    except ValueError:
        raise InputError(f"--budget: give a fraction (0.05) or a percentage (5%) (got {text!r})") from None
    if not 0 < v < 10:
        raise InputError(f"--budget: must be within (0, 1000 %) (got {text!r})")
    return v


def recommend(table: list[dict], budget: float, metric: str = "peak_flow", group: str = "L3") -> str:
    """The cheapest measured point (CPU s per simulated s) whose error in ``metric`` is within ``budget``.

    A point qualifies when |error| + 2 standard errors ≤ budget (demonstrably within the budget); if none
    does, the cheapest with |error| ≤ budget is named with that caveat. Derived from the table only."""
    col, label, kind = METRICS[metric]
    pts = [r for r in table if r["group"] == group and r["kind"] not in ("force", "truth", "cg")
           and math.isfinite(r.get(f"{metric}_err", math.nan)) and math.isfinite(r.get("cpu_s_per_sim_s", math.nan))]
    truth = next((r for r in table if r["group"] == group and r["kind"] == "truth"), None)
    tcost = f"{truth['cpu_s_per_sim_s']:.3g}" if truth and math.isfinite(truth.get("cpu_s_per_sim_s", math.nan)) else "?"

    def unc(r):
        u = r.get(f"{metric}_unc")
        return u if u is not None and math.isfinite(u) else 0.0

    sure = sorted((r for r in pts if abs(r[f"{metric}_err"]) + 2 * unc(r) <= budget), key=lambda r: r["cpu_s_per_sim_s"])
    maybe = sorted((r for r in pts if abs(r[f"{metric}_err"]) <= budget), key=lambda r: r["cpu_s_per_sim_s"])
    pct = f"{100 * budget:g} %"
    if sure:
        r, note = sure[0], ""
    elif maybe:
        r, note = maybe[0], (" — but its uncertainty (2 standard errors) reaches past the budget: more seeds needed "
                             "to be sure")
    else:
        best = min(pts, key=lambda r: abs(r[f"{metric}_err"]), default=None)
        if best is None:
            return f"for ≤ {pct} error in {label}: nothing measured yet"
        return (f"for ≤ {pct} error in {label}: no measured setting qualifies; the closest is {best['label']} "
                f"({100 * best[f'{metric}_err']:+.1f} ± {100 * unc(best):.1f} %, {best['cpu_s_per_sim_s']:.3g} "
                f"CPU-s per simulated second); the truth costs {tcost}")
    return (f"for ≤ {pct} error in {label} use {r['label']} (other settings as the base: "
            f"{_describe(r)}), costing {r['cpu_s_per_sim_s']:.3g} CPU-s per simulated second "
            f"(measured error {100 * r[f'{metric}_err']:+.1f} ± {100 * unc(r):.1f} %; the truth costs {tcost}){note}")


def _describe(r: dict) -> str:
    eng = "exact spherocylinders (reference engine)" if r.get("engine") == "reference" else \
        f"multisphere n = {r.get('spheres_per_rod')}"
    return (f"{eng}, kn = {fmt_value(r.get('stiffness_factor'))} m_p g/d, dt = t_c/{1 / r['dt_over_tc']:.3g}"
            if r.get("dt_over_tc") else eng)
