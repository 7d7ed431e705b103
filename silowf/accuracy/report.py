"""The study's table files: ``accuracy_runs.csv``, ``accuracy_table.csv`` and ``accuracy_table.md``."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

from .config import METRICS
from .table import TABLE_COLUMNS

def fmt_value(v: Any, spec: str = ".3g") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, float):
        return format(v, spec)
    return str(v)


def err_cell(row: dict, key: str) -> str:
    if row.get("kind") == "truth" and METRICS[key][2] == "rel":
        m, sd = row.get(f"{key}_mean"), row.get(f"{key}_std")
        return "truth" if m is None or not math.isfinite(m) else \
            f"{m:.4g}" + (f" ± {100 * sd / abs(m):.0f} %" if sd is not None and math.isfinite(sd) and m else "")
    e, u, sig = row.get(f"{key}_err"), row.get(f"{key}_unc"), row.get(f"{key}_significant")
    if e is None or not math.isfinite(e):
        return "–"
    kind = METRICS[key][2]
    if kind == "abs":
        return f"{e:.2g}" + (f" ± {u:.1g}" if u is not None and math.isfinite(u) else "")
    txt = f"{100 * e:+.1f} ± {100 * u:.1f} %" if u is not None and math.isfinite(u) else f"{100 * e:+.1f} %"
    return txt if sig else f"{txt} (noise)" if sig is False else txt


def write_tables(table: list[dict], rows: list[dict], out: Path, meta: dict[str, Any]) -> tuple[Path, Path, Path]:
    from .. import atomic

    runs_csv = out / "accuracy_runs.csv"
    cols = sorted({k for r in rows for k in r}, key=lambda k: (k not in ("axis", "value", "label", "repeat"), k))
    with open(runs_csv, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        w.writerows(rows)
    tab_csv = out / "accuracy_table.csv"
    with open(tab_csv, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=TABLE_COLUMNS, extrasaction="ignore")
        w.writeheader()
        w.writerows(table)
    lines = [f"Accuracy–cost table ({meta['config']} study), {meta['date']}, {meta['machine']}; "
             f"command: `{meta['command']}`.", "",
             "Errors: relative difference of the seed means from the truth ± its standard error; "
             "'(noise)' = below 2 standard errors (not a trend). Force: median |F_ms − F_exact|/m_p g on the settled "
             "bed (absolute). Drift: |ΔE|/E0, closed elastic box, exact rods with the point's kn and dt.", "",
             "| point | runs | initial flow | peak flow | φ settled | orifice ⟨φ⟩ | orifice ⟨v_z⟩ | force err | "
             "energy drift | CPU s | wall s | CPU s / sim s | CPU µs / grain-step | max RSS MiB | output MiB |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in table:
        name = r["label"] if r["group"] == "L3" else f"L/d=6.1 {r['label']}"
        cpu_sim = r.get("cpu_s_per_sim_s")
        if r["kind"] == "cg":
            cpu_sim_txt = f"+{fmt_value(r.get('cg_cpu_s_per_sim_s'))} (CG)"
        else:
            cpu_sim_txt = fmt_value(cpu_sim)
        lines.append(f"| {name} | {r['finished']}/{r['runs']} | {err_cell(r, 'initial_flow')} | {err_cell(r, 'peak_flow')} | "
                     f"{err_cell(r, 'phi_settled')} | {err_cell(r, 'orifice_phi')} | {err_cell(r, 'orifice_vz')} | "
                     f"{err_cell(r, 'force')} | {err_cell(r, 'energy_drift')} | {fmt_value(r.get('cpu_s'))} | {fmt_value(r.get('wall_s'))} | "
                     f"{cpu_sim_txt} | {fmt_value(r.get('cpu_us_per_grain_step'))} | {fmt_value(r.get('maxrss_mib'))} | "
                     f"{fmt_value(r.get('output_mib'))} |")
    truth = [r for r in table if r["kind"] == "truth"]
    lines += ["", "Truth values (mean ± std over seeds): " + "; ".join(
        f"{'L/d=6.1 ' if t['group'] == 'L6' else ''}{METRICS[k][1]} {fmt_value(t[f'{k}_mean'], '.4g')} ± {fmt_value(t[f'{k}_std'], '.2g')}"
        for t in truth for k in ("initial_flow", "peak_flow", "phi_settled", "orifice_phi", "orifice_vz"))]
    md = out / "accuracy_table.md"
    atomic.write_text(md, "\n".join(lines) + "\n")
    return runs_csv, tab_csv, md
