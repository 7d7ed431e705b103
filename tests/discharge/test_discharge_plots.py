"""Figures: the CSV behind each plot, and PNGs that exist and are not blank."""

from __future__ import annotations

import json

import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest

from silowf import discharge as D
from silowf import plots

G = 1e-5


def make_run(tmp_path, name, rate, ar, D_over_d, total=5.5, md=1.0):
    t = np.arange(0, 200, 0.01)
    M = np.clip((t - 0.05) * rate * G, 0, total)
    fb = 2.0 + 0.1 * np.cos(t)
    res = D.analyse({"time_s": t, "discharged_mass_kg": M, "basal_force_N": fb}, G, md, 9.8 * md,
                    total_mass=total)
    run = tmp_path / name
    run.mkdir()
    D.write_discharge_csv(res, run / "discharge.csv")
    s = {"status": "finished", "n_grains_inserted": int(total / G), "m_Dsilo_kg": md,
         "W_Dsilo_N": 9.8 * md}
    s.update(res.scalars())
    (run / "summary.json").write_text(json.dumps(s))
    (run / "scene.resolved.json").write_text(json.dumps({
        "silo": {"D_over_d_star": D_over_d},
        "grains": {"aspect_ratio": ar, "d_star_m": 0.0038, "shape": "rod" if ar > 1 else "sphere"}}))
    return run, res


def _not_blank(png):
    assert png.stat().st_size > 10_000
    img = mpimg.imread(png)
    assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 300
    gray = img[..., :3].mean(axis=2)
    assert gray.std() > 0.05  # lines, ticks and labels on white
    assert (gray < 0.5).mean() > 0.002  # some dark pixels (curves / text)


@pytest.mark.slow
def test_report_overlays_runs_and_writes_csv_behind_each_plot(tmp_path):
    r1, res1 = make_run(tmp_path, "sph_D10", 3000.0, 1.0, 10.0)
    r2, res2 = make_run(tmp_path, "rod_D12", 2000.0, 3.0, 12.0)
    r3, _ = make_run(tmp_path, "rod_D14", 2500.0, 3.0, 14.0)
    out = tmp_path / "report"
    files = plots.report([r1, r2, r3], out)
    names = {f.name for f in files}
    for stem in ("report_vs_mass", "report_vs_time", "report_rates"):
        assert f"{stem}.png" in names and f"{stem}.csv" in names
        _not_blank(out / f"{stem}.png")
    assert "sph_D10_vs_mass.png" in names and "report_summary.csv" in names
    for f in files:
        assert f.exists()
    curves = pd.read_csv(out / "report_vs_mass.csv")
    assert set(curves["run"]) == {"sph_D10", "rod_D12", "rod_D14"}
    c1 = curves[curves.run == "sph_D10"]
    np.testing.assert_allclose(c1["flow_rate_grains_per_s"], res1.table["flow_rate_grains_per_s"],
                               rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(c1["m_over_mDsilo"], res1.table["m_over_mDsilo"], rtol=1e-6)
    assert c1["D_over_d_star"].iloc[0] == 10.0 and c1["aspect_ratio"].iloc[0] == 1.0
    rates = pd.read_csv(out / "report_rates.csv")
    assert list(rates["run"]) == ["sph_D10", "rod_D12", "rod_D14"]
    row = rates[rates.run == "rod_D12"].iloc[0]
    assert row["initial_flow_rate_grains_per_s"] == pytest.approx(2000.0, rel=1e-6)
    assert row["flow_rate_classification"] == "constant"
    summ = pd.read_csv(out / "report_summary.csv")
    assert len(summ) == 3 and "status" in summ.columns


def test_plot_run_single(tmp_path):
    run, res = make_run(tmp_path, "one", 1500.0, 4.5, 11.0)
    files = plots.plot_run(run)
    assert {f.name for f in files} == {"one_vs_mass.png", "one_vs_mass.csv", "one_vs_time.png",
                                       "one_vs_time.csv"}
    for f in files:
        if f.suffix == ".png":
            _not_blank(f)
    t = pd.read_csv(run / "plots" / "one_vs_time.csv")
    np.testing.assert_allclose(t["t_since_open_s"], res.table["t_since_open_s"], atol=1e-9)
    np.testing.assert_allclose(t["Fb_over_WDsilo"], res.table["Fb_over_WDsilo"], rtol=1e-6)
    assert plots.load_run(run).title == "$d^*$ = 3.8 mm, $D/d^*$ = 11, $L/d$ = 4.5"


def test_report_rejects_run_without_discharge_csv(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises((FileNotFoundError, OSError)):
        plots.report([tmp_path / "empty"], tmp_path / "out")
