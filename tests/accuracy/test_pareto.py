"""The accuracy study's Pareto figure: under silowf's style (legends ≥ 8 pt, mathtext), one panel per metric
some point measured and none for the others, in the format its file name asks for."""

from __future__ import annotations

import math

from silowf import styles
from silowf.accuracy.config import METRICS
from silowf.accuracy.pareto import pareto_figure


def _row(axis, kind, cost, **errs):
    r = {"axis": axis, "kind": kind, "cpu_s_per_sim_s": cost}
    for k in METRICS:
        r[f"{k}_err"], r[f"{k}_unc"], r[f"{k}_significant"] = errs.get(k, math.nan), 0.01, True
    return r


def test_pareto_panels_only_for_measured_metrics_journal_type(tmp_path, monkeypatch):
    table = [_row("truth", "truth", 100.0, peak_flow=0.0, initial_flow=0.0),
             _row("resolution", "run", 5.0, peak_flow=0.2, initial_flow=0.1),
             _row("resolution", "run", 9.0, peak_flow=0.03),
             _row("dt", "run", 6.0, peak_flow=-0.04)]
    drawn, real = [], styles.save

    def keep(fig, base, formats=("png",)):
        fig.canvas.draw()
        drawn.append(fig)
        return real(fig, base, formats)

    monkeypatch.setattr(styles, "save", keep)
    monkeypatch.setattr(styles.pyplot(), "close", lambda fig=None: None)
    path = pareto_figure(table, tmp_path / "pareto.svg", budget=0.05)
    assert path == tmp_path / "pareto.svg" and path.read_bytes()[:5] == b"<?xml"
    (fig,) = drawn
    shown = [ax for ax in fig.axes if ax.axison]
    # peak and initial flow measured, nothing else: two panels (+ the key, no frame), no empty ones
    assert len(shown) == 2 and len(fig.axes) == 3
    assert [ax.get_title() for ax in shown] == [r"initial flow rate $W_\mathrm{initial}$",
                                               r"peak flow rate $W_\mathrm{peak}$"]
    for ax in shown:
        assert ax.get_lines() and "$" in ax.get_ylabel()
        texts = ax.get_legend().get_texts()
        assert texts and all(t.get_fontsize() >= styles.MIN_LEGEND_PT for t in texts)
    assert {t.get_text() for t in shown[1].get_legend().get_texts()} == {"dt", "resolution", "budget 5 %"}
