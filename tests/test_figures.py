"""Figures a journal would take: every figure in each format asked for, legends ≥ 8 pt and axis labels
≥ 9 pt read back from the matplotlib objects, no axes without data, a single run's rates without
single-dot panels, the shear rate masked where the packing is dilute, lengths in d*."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from silowf import discharge as D
from silowf import plots, styles
from silowf.campaign import figures
from silowf.cli import main

G = 1e-5  # grain mass [kg]


def make_run(tmp_path, name, rate, ar, D_over_d, total=0.6, md=0.5):
    """A run directory from the real discharge analysis of a constant flow of ``rate`` grains/s."""
    t = np.arange(0, 60, 0.01)
    M = np.clip((t - 0.05) * rate * G, 0, total)
    res = D.analyse({"time_s": t, "discharged_mass_kg": M, "basal_force_N": 2.0 + 0.1 * np.cos(t)}, G, md,
                    9.8 * md, total_mass=total)
    run = tmp_path / name
    run.mkdir()
    D.write_discharge_csv(res, run / "discharge.csv")
    s = {"status": "finished", "n_grains_inserted": int(total / G), "m_Dsilo_kg": md, "W_Dsilo_N": 9.8 * md}
    s.update(res.scalars())
    (run / "summary.json").write_text(json.dumps(s))
    (run / "scene.resolved.json").write_text(json.dumps({
        "silo": {"D_over_d_star": D_over_d},
        "grains": {"aspect_ratio": ar, "d_star_m": 0.0038, "shape": "rod" if ar > 1 else "sphere"}}))
    return run


@pytest.fixture
def drawn(monkeypatch):
    """The figures handed to styles.save (kept open for inspection): [(name, fig)]."""
    figs = []
    real = styles.save

    def keep(fig, base, formats=("png",)):
        figs.append((base.name, fig))
        fig.canvas.draw()  # resolve the layout as saved
        return real(fig, base, formats)

    monkeypatch.setattr(styles, "save", keep)
    monkeypatch.setattr(styles.pyplot(), "close", lambda fig=None: None)
    return figs


def _has_data(ax) -> bool:
    lines = [ln for ln in ax.get_lines() if np.size(ln.get_xdata()) > 0]
    return bool(lines or ax.collections or ax.images or ax.patches or not ax.axison)


def check_typography(name, fig):
    for ax in fig.axes:
        if getattr(ax, "_colorbar", None) is not None or ax.get_label() == "<colorbar>":
            continue
        assert _has_data(ax), f"{name}: an axes without data"
        for lab in (ax.xaxis.label, ax.yaxis.label):
            if lab.get_text():
                assert lab.get_fontsize() >= styles.MIN_LABEL_PT, (name, lab.get_text(), lab.get_fontsize())
        leg = ax.get_legend()
        if leg is not None:
            for txt in leg.get_texts():
                assert txt.get_fontsize() >= styles.MIN_LEGEND_PT, (name, txt.get_text(), txt.get_fontsize())


SIGNATURES = {"png": b"\x89PNG", "pdf": b"%PDF", "svg": b"<?xml"}


@pytest.mark.slow
def test_report_writes_every_figure_in_each_format_with_journal_type_sizes(tmp_path, drawn):
    runs = [make_run(tmp_path, "sph_D10", 3000.0, 1.0, 10.0), make_run(tmp_path, "rod_D12", 2000.0, 3.0, 12.0),
            make_run(tmp_path, "rod_D14", 2500.0, 3.0, 14.0)]
    out = tmp_path / "report"
    files = plots.report(runs, out, formats=("png", "pdf", "svg"))
    stems = {f.stem for f in files if f.suffix != ".csv"}
    assert {"report_vs_mass", "report_vs_time", "report_rates", "rod_D12_vs_mass"} <= stems
    for stem in stems:
        for fmt, sig in SIGNATURES.items():
            assert (out / f"{stem}.{fmt}").read_bytes()[:len(sig)] == sig, (stem, fmt)
    assert drawn and {n for n, _ in drawn} == stems
    for name, fig in drawn:
        check_typography(name, fig)
    rates = dict(drawn)["report_rates"]
    assert len(rates.axes) == 2  # rates (initial, peak) and their ratio, not three panels of dots
    ratio_ax = rates.axes[1]
    assert "increasing above 1.1" in [t.get_text() for t in ratio_ax.get_legend().get_texts()]
    assert "$" in rates.axes[0].get_ylabel() and "s$^{-1}$" in rates.axes[0].get_ylabel()


@pytest.mark.slow
def test_single_run_rates_show_the_curve_and_the_initial_rate_with_its_band(tmp_path, drawn):
    run = make_run(tmp_path, "one", 1500.0, 4.5, 11.0)
    plots.report([run], tmp_path / "r")
    fig = dict(drawn)["report_rates"]
    assert len(fig.axes) == 1
    ax = fig.axes[0]
    curve = max(ax.get_lines(), key=lambda ln: np.size(ln.get_xdata()))
    assert np.size(curve.get_xdata()) > 100  # the flow-rate curve, not a dot
    summary = json.loads((run / "summary.json").read_text())
    qi = summary["initial_flow_rate_grains_per_s"]
    assert qi == pytest.approx(1500.0, rel=1e-3)
    band = [c for c in ax.collections if c.get_label().startswith("$W_\\mathrm{initial}$")]
    assert len(band) == 1
    ys = band[0].get_paths()[0].vertices[:, 1]
    noise = summary["relative_noise_estimate"] * qi
    assert ys.min() == pytest.approx(qi - noise, rel=1e-6) and ys.max() == pytest.approx(qi + noise, rel=1e-6)
    thr = [ln for ln in ax.get_lines() if "increasing above" in ln.get_label()]
    assert thr and thr[0].get_ydata()[0] == pytest.approx(1.1 * qi)
    assert fig._suptitle.get_text().startswith("one: ")  # the run's title


@pytest.mark.slow
def test_report_cli_formats_and_refusal(tmp_path, capsys):
    run = make_run(tmp_path, "one", 1500.0, 4.5, 11.0)
    assert main(["report", str(run), "-o", str(tmp_path / "o"), "--format", "pdf,svg"]) == 0
    names = {p.name for p in (tmp_path / "o").iterdir()}
    assert {"report_rates.pdf", "report_rates.svg", "report_vs_time.pdf", "report_vs_mass.svg"} <= names
    assert not any(n.endswith(".png") for n in names)
    assert main(["report", str(run), "-o", str(tmp_path / "bad"), "--format", "png,tiff"]) == 2
    err = capsys.readouterr().err
    assert err.count("error") == 1 and "--format" in err and "tiff" in err and "png, pdf, svg" in err
    assert not (tmp_path / "bad").exists()


def _campaign_df(store_root, cases):
    """A summary table and run directories (real discharge analysis) for flow_curves & co."""
    rows = []
    for k, (ld, d_over, rate) in enumerate(cases):
        for rep in range(2):
            rid = f"r{k}{rep}"
            run = make_run(store_root, rid, rate * (1 + 0.02 * rep), ld, d_over)
            s = json.loads((run / "summary.json").read_text())
            rows.append({"run_id": rid, "case_id": f"c{k}", "status": "finished", "sweep": None, "label": f"c{k}",
                         "L_over_d": ld, "silo_diameter_m": 0.05, "D_over_d_star": d_over, "Dsilo_over_D": 2.0,
                         **{c: s[c] for c in ("initial_flow_rate_grains_per_s", "peak_flow_rate_grains_per_s",
                                              "flow_rate_ratio", "flow_rate_classification")}})
    return pd.DataFrame(rows), SimpleNamespace(run_dir=lambda rid: store_root / rid)


@pytest.mark.slow
def test_campaign_figures_in_each_format_with_journal_type_sizes(tmp_path, drawn):
    df, store = _campaign_df(tmp_path, [(3.0, 5.0, 800.0), (3.0, 6.0, 1200.0), (1.0, 5.0, 1000.0)])
    files = figures.make_all(SimpleNamespace(name="c"), store, df, tmp_path / "figs", formats=("png", "svg"))
    for stem in ("flow_curves", "flow_rates_vs_D", "regime_map"):
        for fmt in ("png", "svg", "csv"):
            assert tmp_path / "figs" / f"{stem}.{fmt}" in files
    for name, fig in drawn:
        check_typography(name, fig)
    curves = dict(drawn)["flow_curves"]
    assert [ax.get_title() for ax in curves.axes] == ["$L/d$ = 1", "$L/d$ = 3"]
    assert curves.axes[0].get_xlabel().startswith(r"$m/m_{D_\mathrm{silo}}$")


def test_campaign_figures_without_finished_runs_have_no_empty_axes(tmp_path, drawn):
    df = pd.DataFrame(columns=["run_id", "case_id", "status", *figures.CASE_KEYS, "flow_rate_classification"])
    figures.make_all(SimpleNamespace(name="c"), SimpleNamespace(run_dir=lambda rid: tmp_path), df, tmp_path / "f")
    for name, fig in drawn:
        check_typography(name, fig)
        assert all(not ax.axison for ax in fig.axes), name  # one message, no empty frames


def _fields(phi, gamma):
    from cg.fields import Fields
    from cg.grids import AxisymmetricGrid
    from cg.kernels import Kernel

    shape = phi.shape
    grid = AxisymmetricGrid(0.02, 0.0, 0.04, shape)
    return Fields(grid, Kernel("gaussian", 0.002), density=np.full(shape, 600.0), packing_fraction=phi,
                  momentum=np.zeros(shape + (3,)), velocity=np.ones(shape + (3,)) * 0.1,
                  contact_stress=np.zeros(shape + (3, 3)), shear_rate_magnitude=gamma)


@pytest.mark.slow
def test_fields_figure_masks_the_shear_rate_where_dilute_and_draws_lengths_in_d_star(tmp_path, drawn):
    from cg import plot

    phi = np.full((8, 16), 0.55)
    phi[:, 12:] = 0.1  # the free surface: dilute
    gamma = np.full(phi.shape, 5.0)
    gamma[:, 12:] = 500.0  # hot pixels of a few fast grains
    f = _fields(phi, gamma)
    shown = plot._scalar(f, "shear_rate_magnitude")
    assert np.isnan(shown[:, 12:]).all() and (shown[:, :12] == 5.0).all()
    assert (plot._scalar(f, "packing_fraction")[:, 12:] == 0.1).all()  # only the shear rate is masked
    d_star = 0.004
    plot.figure7([f, f], titles=["80 % bed", "60 % bed"], path=tmp_path / "fields_rz.png", d_star_m=d_star,
                 suptitle="run: $L/d$ = 3", formats=("png", "pdf"))
    assert (tmp_path / "fields_rz.png").is_file() and (tmp_path / "fields_rz.pdf").is_file()
    (name, fig), = drawn
    check_typography(name, fig)
    panels = [ax for ax in fig.axes if ax.get_xlabel()]
    assert panels[0].get_xlabel() == "$x/d^*$" and panels[0].get_ylabel() == "$z/d^*$"
    assert panels[0].get_xlim()[1] == pytest.approx(0.02 / d_star)  # r_max in d*
    assert fig._suptitle.get_text() == "run: $L/d$ = 3"
    gamma_mesh = panels[-1].collections[0]
    assert np.nanmax(gamma_mesh.get_array()) == pytest.approx(5.0)  # no hot pixel left on the colour scale


@pytest.mark.slow
def test_report_draws_the_fields_figure_of_a_run_with_fields_h5_in_the_units_asked(tmp_path, drawn):
    import h5py

    from silowf.rundir import FIELDS_H5

    run = make_run(tmp_path, "rods", 1500.0, 3.0, 7.0)
    phi = np.full((8, 16), 0.55)
    with h5py.File(run / FIELDS_H5, "w") as h5:
        h5.attrs["snapshots"] = ["bed_80pct"]
        grp = _fields(phi, np.full(phi.shape, 5.0)).to_hdf5(h5, name="snapshots/bed_80pct")
        grp.attrs.update({"bed_height_fraction": 0.8, "bed_height_fraction_reached": True,
                          "bed_height_fraction_shown": 0.79, "time_s": 0.72})
    files = plots.report([run], tmp_path / "o", formats=("png", "svg"), units="m")
    assert tmp_path / "o" / "rods_fields_rz.svg" in files and (tmp_path / "o" / "rods_fields_rz.png").is_file()
    fig = dict(drawn)["rods_fields_rz"]
    check_typography("rods_fields_rz", fig)
    panels = [ax for ax in fig.axes if ax.get_xlabel()]
    assert panels[0].get_xlabel() == "$x$ (m)" and panels[0].get_title() == "79 % bed, $t$ = 0.72 s"
    assert fig._suptitle.get_text().startswith("rods: ")
