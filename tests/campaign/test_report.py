"""Campaign figures: PNG + CSV, and the CSVs against the run outputs."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from silowf.campaign import load_campaign, write_report

from camphelp import fill_runs, run_cli


def test_report_figures_and_their_data(write_campaign, tmp_path, monkeypatch):
    monkeypatch.setenv("FAKE_RUN_SLEEP", "0.01")
    p = write_campaign("""
        base: scenes/tiny.yaml
        set: {silo.diameter: 12 d*}
        zip:
          grains.shape: [sphere, rod]
          grains.aspect_ratio: [1, 3]
          grains.spheres_per_rod: [1, 3]
        grid:
          silo.orifice_diameter: ["5 d*", "6 d*"]
        repeats: 2
        overrides:                                # 0.55: the fake engine fails → not in the figures
          - where: {silo.orifice_diameter: "6 d*", grains.shape: rod}
            set: {contact.restitution: 0.55}
            repeats: 1
    """)
    c = load_campaign(p)
    out = tmp_path / "out"
    fill_runs(c, out)
    files = write_report(c, out)
    names = sorted(f.name for f in files)
    for stem in ("flow_curves", "flow_rates_vs_D", "regime_map"):
        assert f"{stem}.png" in names and f"{stem}.csv" in names
        png = out / "figures" / f"{stem}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000
    summ = pd.read_csv(out / "summary.csv")
    fin = summ[summ["status"] == "finished"]
    rates = pd.read_csv(out / "figures" / "flow_rates_vs_D.csv")
    assert len(rates) == 3 and (rates["initial_n"] == 2).all()
    assert (summ["status"] == "failed").sum() == 1
    for _, row in rates.iterrows():
        g = fin[fin["case_id"] == row["case_id"]]
        assert row["initial_mean"] == pytest.approx(g["initial_flow_rate_grains_per_s"].mean())
        assert row["peak_std"] == pytest.approx(g["peak_flow_rate_grains_per_s"].std(ddof=1))
        assert row["ratio_mean"] == pytest.approx(g["flow_rate_ratio"].mean())
    reg = pd.read_csv(out / "figures" / "regime_map.csv")
    assert dict(zip(reg["L_over_d"].round(6), reg["regime"])) == {1.0: "constant", 3.0: "increasing"}
    curves = pd.read_csv(out / "figures" / "flow_curves.csv")
    assert set(curves["case_id"]) == set(fin["case_id"])
    # the mean curve is the mean of the repeats' discharge.csv interpolated at the same m/m_Dsilo
    cid = fin["case_id"].iloc[0]
    sub = curves[curves["case_id"] == cid]
    x = sub["m_over_mDsilo"].to_numpy()[37]
    vals = []
    for rid in fin[fin["case_id"] == cid]["run_id"]:
        d = pd.read_csv(out / "runs" / rid / "discharge.csv").sort_values("m_over_mDsilo")
        vals.append(np.interp(x, d["m_over_mDsilo"], d["flow_rate_grains_per_s"]))
    assert sub["flow_mean_grains_per_s"].to_numpy()[37] == pytest.approx(np.mean(vals))
    assert sub["flow_min_grains_per_s"].to_numpy()[37] == pytest.approx(min(vals))
    # CLI
    r = run_cli(["campaign", "report", p, "-o", out, "--figures", tmp_path / "figs"])
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "figs" / "regime_map.png").exists()


def test_report_without_finished_runs_still_writes_empty_figures(write_campaign, tmp_path):
    p = write_campaign("base: scenes/tiny.yaml\n")
    c = load_campaign(p)
    out = tmp_path / "out"
    from silowf.campaign.store import Store
    Store(out).write_plan(c, {})
    files = write_report(c, out)
    assert len(files) == 8
    assert pd.read_csv(out / "summary.csv")["status"].tolist() == ["pending"]
