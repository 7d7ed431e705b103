"""Campaign figures: PNG + CSV, and the CSVs against the run outputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from silowf.campaign import load_campaign, write_report

from camphelp import SPHERES_AND_RODS, fill_runs, run_cli


def fake_rate(r: float, m: float) -> float:
    """The fake engine's flow rate at m/m_Dsilo = m over its initial rate, for a run of flow_rate_ratio r
    (linear in m, so a band's mean is the rate at the band's centre)."""
    return 1 + (r - 1) * (1 - m / 5)


#: trend bands of flow_trend.csv by name, with their centres: the late band [0.35, 0.55] is at 0.45
TREND_CENTRES = {"early": 4.85, "fixed": 0.9, "mid": 0.65, "upper": 1.6}


def check_trend_and_bands(out, summ: pd.DataFrame, bands_rel: float) -> None:
    """flow_trend.csv's late/<band> ratios and flow_bands.csv's band rates against the fake engine's law,
    per case (2 runs each)."""
    for _, row in pd.read_csv(out / "figures" / "flow_trend.csv").iterrows():
        r = summ[summ["case_id"] == row["case_id"]]["flow_rate_ratio"]
        assert row["n_runs"] == 2
        for name, centre in TREND_CENTRES.items():
            expect = np.mean([fake_rate(x, 0.45) / fake_rate(x, centre) for x in r])
            assert row[f"late_over_{name}_mean"] == pytest.approx(expect, rel=1e-3), name
    for _, row in pd.read_csv(out / "figures" / "flow_bands.csv").iterrows():
        g = summ[summ["case_id"] == row["case_id"]]
        mc = 0.5 * (row["m_lo"] + row["m_hi"])
        expect = np.mean([q0 * fake_rate(r, mc) for q0, r in
                          zip(g["initial_flow_rate_grains_per_s"], g["flow_rate_ratio"])])
        assert row["rate_mean_grains_per_s"] == pytest.approx(expect, rel=bands_rel) and row["n_runs"] == 2


@pytest.mark.slow
def test_report_figures_and_their_data(write_campaign, tmp_path, monkeypatch):
    monkeypatch.setenv("FAKE_RUN_SLEEP", "0.01")
    p = write_campaign(SPHERES_AND_RODS + """\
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


@pytest.mark.slow
def test_report_without_finished_runs_still_writes_empty_figures(write_campaign, tmp_path):
    p = write_campaign("base: scenes/tiny.yaml\n")
    c = load_campaign(p)
    out = tmp_path / "out"
    from silowf.campaign.store import Store
    Store(out).write_plan(c, {})
    files = write_report(c, out)
    assert len(files) == 26
    assert {"trend.csv", "trend_runs.csv"} <= {Path(f).name for f in files}
    assert pd.read_csv(out / "summary.csv")["status"].tolist() == ["pending"]


@pytest.mark.slow
def test_bulk_figures_beverloo_basal_force_packing(write_campaign, tmp_path, monkeypatch):
    monkeypatch.setenv("FAKE_RUN_SLEEP", "0.01")
    p = write_campaign("""
        base: scenes/tiny.yaml
        set: {silo.diameter: 14 d*}
        grid:
          silo.orifice_diameter: ["4 d*", "5 d*", "6 d*", "7 d*"]
        repeats: 2
    """)
    c = load_campaign(p)
    out = tmp_path / "out"
    fill_runs(c, out)
    files = {f.name for f in write_report(c, out)}
    assert {"beverloo.png", "beverloo.csv", "beverloo_fit.csv", "basal_force.png", "basal_force.csv",
            "packing_vs_aspect.png", "packing_vs_aspect.csv", "orifice_curves.png", "orifice_curves.csv", "flow_trend.png", "flow_trend.csv",
            "regime_trend.png", "regime_trend.csv", "flow_bands.csv"} <= files
    summ = pd.read_csv(out / "summary.csv")
    fit = pd.read_csv(out / "figures" / "beverloo_fit.csv")
    assert len(fit) == 1 and fit["n_orifices"].iloc[0] == 4 and fit["n_runs"].iloc[0] == 8
    # the fake engine's flow rate is 10 (D/d*)^2.5 grains/s (± 6 % seed noise): Beverloo with k = 0 and
    # C = 10 m_p / (d*^2.5 rho_b sqrt(g))
    import json
    res = json.loads((out / "runs" / summ["run_id"].iloc[0] / "scene.resolved.json").read_text())
    gr = res["grains"]
    rho_b = summ["packing_fraction_settled"].mean() * gr["density_kg_m3"]
    C = 10 * gr["mass_kg"] / (gr["d_star_m"] ** 2.5 * rho_b * np.sqrt(res["gravity_m_per_s2"]))
    assert fit["C"].iloc[0] == pytest.approx(C, rel=0.15)
    assert abs(fit["k"].iloc[0]) < max(0.3, 3 * fit["k_err"].iloc[0])
    # basal force: the fake's F_b/W_Dsilo = 0.2 while m/m_Dsilo falls 5 -> 0: early ratio = mean(0.2 / m)
    bf = pd.read_csv(out / "figures" / "basal_force.csv")
    m = np.linspace(0, 5, 101)
    sel = (m >= 3.0) & (m <= 4.5)
    assert bf["Fb_over_weight_early_mean"].iloc[0] == pytest.approx(np.mean(0.2 / m[sel]), rel=1e-6)
    assert bf["mean"].to_numpy() == pytest.approx(0.2)
    pk = pd.read_csv(out / "figures" / "packing_vs_aspect.csv")
    assert pk["phi_mean"].iloc[0] == pytest.approx(summ["packing_fraction_settled"].mean())
    # orifice region: the fake's phi = 0.5 + 0.1 t at m/m_Dsilo = 5 (1 - t/2): phi = 0.5 + 0.2 (1 - m/5)
    oc = pd.read_csv(out / "figures" / "orifice_curves.csv")
    phi = oc[oc["field"] == "phi"]
    assert len(phi) and phi["mean"].to_numpy() == pytest.approx(0.5 + 0.2 * (1 - phi["m_over_mDsilo"] / 5), rel=1e-6)
    # flow trend: the fake's flow rate is q0 (1 + (r - 1) t/2) while m/m_Dsilo = 5 (1 - t/2): linear in m,
    # so the window means are the values at the window centres: early band [4.75, 4.95] (centre 4.85),
    # late band [0.35, 0.55] (centre 0.45)
    check_trend_and_bands(out, summ, bands_rel=2e-3)
    fb = pd.read_csv(out / "figures" / "flow_bands.csv")
    assert set(zip(fb["m_lo"], fb["m_hi"])) == {(3.0, 3.4), (2.2, 2.6), (1.4, 1.8), (1.0, 1.4), (0.8, 1.0),
                                                (0.55, 0.75), (0.35, 0.55), (0.15, 0.35)}


@pytest.mark.slow
def test_flow_trend_ratios_use_their_bands(write_campaign, tmp_path, monkeypatch):
    """Rods: the fake's flow rate rises (q = 1 + (r - 1)(1 - m/5), r ≈ 1.2), so each band mean is the rate at
    the band's centre and every ratio of the late band [0.35, 0.55] differs with the reference band chosen."""
    monkeypatch.setenv("FAKE_RUN_SLEEP", "0.01")
    p = write_campaign("""
        base: scenes/tiny.yaml
        set: {silo.diameter: 14 d*, grains.shape: rod, grains.aspect_ratio: 3, grains.spheres_per_rod: 3}
        grid:
          silo.orifice_diameter: ["5 d*", "6 d*"]
        repeats: 2
    """)
    c = load_campaign(p)
    out = tmp_path / "out"
    fill_runs(c, out)
    write_report(c, out)
    summ = pd.read_csv(out / "summary.csv")
    assert (summ["flow_rate_ratio"] > 1.1).all()
    assert len(pd.read_csv(out / "figures" / "flow_trend.csv")) == 2
    check_trend_and_bands(out, summ, bands_rel=1e-3)


@pytest.mark.slow
def test_per_case_tables_and_legends_name_the_sweep(write_campaign, tmp_path, monkeypatch):
    """Two sweeps with the same orifice and silo (two fills) stay apart in every per-case table and legend."""
    monkeypatch.setenv("FAKE_RUN_SLEEP", "0.01")
    p = write_campaign("""
        base: scenes/tiny.yaml
        set: {silo.diameter: 14 d*, silo.orifice_diameter: "6 d*", grains.shape: rod, grains.aspect_ratio: 3,
              grains.spheres_per_rod: 3}
        sweeps:
          - name: short-fill
            repeats: 2
          - name: tall-fill
            set: {grains.count: 150}
            repeats: 2
          - grid: {silo.orifice_diameter: ["5 d*"]}
    """)
    c = load_campaign(p)
    out = tmp_path / "out"
    fill_runs(c, out)
    write_report(c, out)
    sweep_of = {r.case_id: r.sweep for r in c.runs}
    assert sorted(map(str, set(sweep_of.values()))) == ["None", "short-fill", "tall-fill"]
    for stem in ("flow_curves", "flow_rates_vs_D", "regime_map", "flow_bands", "flow_trend"):
        t = pd.read_csv(out / "figures" / f"{stem}.csv")
        assert list(t.columns[:3]) == ["case_id", "sweep", "label"], stem
        got = {cid: (s if isinstance(s, str) else None) for cid, s in zip(t["case_id"], t["sweep"])}
        assert got == {cid: sweep_of[cid] for cid in got} and len(got) == 3, stem
    from silowf.campaign.figures import case_label
    curves = pd.read_csv(out / "figures" / "flow_curves.csv")
    labels = {sweep_of[cid]: case_label(g) for cid, g in curves.groupby("case_id")}
    assert labels["short-fill"].startswith("short-fill: D/d* = 6")
    assert labels["tall-fill"].startswith("tall-fill: D/d* = 6")
    assert labels[None].startswith("D/d* = 5")


@pytest.mark.slow
def test_report_formats_journal_legends_and_refused_format(write_campaign, tmp_path, monkeypatch):
    """Every campaign figure (the bulk ones too) in each --format asked for, drawn under silowf's style:
    legends ≥ 8 pt, mathtext axis labels, no empty frame; a bad --format is refused before anything is written."""
    from silowf import styles

    monkeypatch.setenv("FAKE_RUN_SLEEP", "0.01")
    p = write_campaign("""
        base: scenes/tiny.yaml
        set: {silo.diameter: 14 d*}
        grid:
          silo.orifice_diameter: ["4 d*", "5 d*", "6 d*"]
        repeats: 2
    """)
    c = load_campaign(p)
    out = tmp_path / "out"
    fill_runs(c, out)
    drawn, real = [], styles.save

    def keep(fig, base, formats=("png",)):
        fig.canvas.draw()
        drawn.append((base.name, [(ax.axison, bool(ax.get_lines() or ax.collections), ax.get_xlabel(),
                                   [t.get_fontsize() for t in (ax.get_legend().get_texts() if ax.get_legend() else [])])
                                  for ax in fig.axes]))
        return real(fig, base, formats)

    monkeypatch.setattr(styles, "save", keep)
    files = {f.name for f in write_report(c, out, formats=("pdf", "svg"))}
    stems = {n for n, _ in drawn}
    assert {"beverloo", "basal_force", "packing_vs_aspect", "flow_trend", "regime_trend", "stagnant_zone",
            "orifice_curves", "flow_curves", "flow_rates_vs_D", "regime_map"} <= stems
    assert {f"{s}.{fmt}" for s in stems for fmt in ("pdf", "svg")} <= files and not any(f.endswith(".png") for f in files)
    for name, axes in drawn:
        for shown, has_data, xlabel, legend_pt in axes:
            assert has_data or not shown, f"{name}: an empty frame"
            assert all(pt >= styles.MIN_LEGEND_PT for pt in legend_pt), (name, legend_pt)
            assert not any(plain in xlabel for plain in (" / ", "_Dsilo", "d*")), (name, xlabel)  # mathtext
    # CLI: a bad format is one message, exit 2, nothing written
    figs = tmp_path / "figs"
    r = run_cli(["campaign", "report", p, "-o", out, "--figures", figs, "--format", "png,tiff"])
    assert r.returncode == 2 and r.stderr.count("error") == 1 and "--format" in r.stderr and "tiff" in r.stderr
    assert not figs.exists()
    r = run_cli(["campaign", "report", p, "-o", out, "--figures", figs, "--format", "svg"])
    assert r.returncode == 0, r.stderr
    assert (figs / "beverloo.svg").is_file() and not (figs / "beverloo.png").exists()
