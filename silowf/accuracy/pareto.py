"""The Pareto figure: |error| of each metric against CPU s per simulated s, per axis (``pareto.png``), drawn
under silowf's style (:mod:`silowf.styles`); a metric no point measured gets no panel."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .. import styles
from .config import METRICS

#: panel titles (mathtext) of the metrics of :data:`~silowf.accuracy.config.METRICS`
TITLES = {"initial_flow": r"initial flow rate $W_\mathrm{initial}$", "peak_flow": r"peak flow rate $W_\mathrm{peak}$",
          "phi_settled": r"settled packing fraction $\phi$", "orifice_phi": r"orifice region $\langle\phi\rangle$",
          "orifice_vz": r"orifice region $\langle v_z\rangle$",
          "force": r"contact force error, median $|\Delta F|/m_p g$",
          "energy_drift": r"energy drift $|\Delta E|/E_0$, closed elastic box"}
KEY_TEXT = "filled: error > 2 standard errors\nopen: within noise\nbars: ±1 standard error\ncg: cost = run + CG"


def _curves(table: list[dict], key: str) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """Per axis of the study: (axis, cost, |error|, its standard error, significant) of the metric, by cost."""
    scale = 100 if METRICS[key][2] == "rel" else 1
    out = []
    for axis in sorted({r["axis"] for r in table if r["kind"] != "truth"}):
        xs, ys, es, sig = [], [], [], []
        for r in table:
            if r["axis"] != axis or r["kind"] == "truth":
                continue
            x = r.get("cpu_s_per_sim_s")
            if r["kind"] == "cg" and math.isfinite(r.get("cg_cpu_s_per_sim_s", math.nan)):
                x = (x or 0) + r["cg_cpu_s_per_sim_s"]
            y, u = r.get(f"{key}_err"), r.get(f"{key}_unc")
            if x is None or y is None or not (math.isfinite(x) and math.isfinite(y)):
                continue
            xs.append(x)
            ys.append(abs(y) * scale)
            es.append((u if u is not None and math.isfinite(u) else 0) * scale)
            sig.append(bool(r.get(f"{key}_significant")))
        if xs:
            o = np.argsort(xs)
            out.append((axis, *(np.asarray(a)[o] for a in (xs, ys, es, sig))))
    return out


def pareto_figure(table: list[dict], path: Path, budget: float | None = None) -> Path:
    """Draw the figure into ``path`` (its suffix the format: png, pdf or svg); returns ``path``."""
    plt = styles.pyplot()
    panels = [(key, c) for key in METRICS if (c := _curves(table, key))]
    with styles.style():
        ncol = 4 if len(panels) >= 4 else len(panels) + 1
        nrow = math.ceil((len(panels) + 1) / ncol)
        fig, axs = plt.subplots(nrow, ncol, figsize=(4.3 * ncol, 4.0 * nrow), squeeze=False)
        flat = list(axs.flat)
        for ax, (key, curves) in zip(flat, panels):
            rel = METRICS[key][2] == "rel"
            for axis, xs, ys, es, sig in curves:
                line, = ax.plot(xs, ys, "-", alpha=0.6, label=axis)
                ax.errorbar(xs, ys, yerr=es, fmt="none", ecolor=line.get_color(), alpha=0.5)
                ax.scatter(xs[sig], ys[sig], color=line.get_color(), zorder=3)
                ax.scatter(xs[~sig], ys[~sig], facecolors="none", edgecolors=line.get_color(), zorder=3)
            if budget and rel:
                ax.axhline(100 * budget, color="k", ls=":", lw=1, label=f"budget {100 * budget:g} %")
            ax.set_xscale("log")
            ax.set_yscale("symlog", linthresh=0.5 if rel else 1e-6)
            ax.set_title(TITLES.get(key, METRICS[key][1]))
            ax.set_xlabel(r"CPU s per simulated s")
            ax.set_ylabel(r"$|\mathrm{error}|$ (%)" if rel else "value")
            ax.legend()
        key_ax = flat[len(panels)]
        key_ax.axis("off")
        key_ax.text(0, 0.5, KEY_TEXT if panels else "no point of the study was measured\n\n" + KEY_TEXT,
                    va="center")
        for ax in flat[len(panels) + 1:]:
            ax.remove()
        return styles.save(fig, path.with_suffix(""), (path.suffix.lstrip(".") or "png",))[0]
