"""``OUT_ROOT/summary.csv`` and ``summary.parquet``: one row per run of the campaign, rebuilt from disk.

Nothing is accumulated in memory between calls: every call re-reads each run's ``summary.json`` (and
``orifice_region.csv`` if present), so the table always matches what is on disk. Both files are written
atomically.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import atomic
from ..errors import InputError
from ..rundir import ORIFICE_CSV, SUMMARY, RunSummary
from .spec import Campaign
from .store import RunState, Store

ID_COLUMNS = ["run_id", "case_id", "case_index", "repeat", "seed", "sweep", "label", "status", "error"]
DERIVED_COLUMNS = ["L_over_d", "D_over_d_star", "Dsilo_over_D", "silo_diameter_m", "orifice_diameter_m",
                   "n_grains"]
RESULT_COLUMNS = [
    "initial_flow_rate_grains_per_s", "peak_flow_rate_grains_per_s", "flow_rate_ratio",
    "flow_rate_classification", "classification_reliable", "packing_fraction_settled",
    "orifice_phi_mean", "orifice_vz_mean_m_per_s", "orifice_Ozz_mean",
    "n_grains_inserted", "n_grains_discharged", "end_reason", "clogged", "discharge_duration_s",
    "wall_time_s", "cpu_time_s", "ranks", "engine", "engine_version", "silowf_version",
    "started_unix", "finished_unix",
]


def orifice_means(run_dir: Path, summary: dict[str, Any] | None) -> dict[str, float | None]:
    """⟨φ⟩, ⟨v_z⟩, ⟨O_zz⟩ in the orifice region, averaged over the discharge: from the opening to the discharge's
    end (:attr:`silowf.rundir.RunSummary.discharge_end_s`, never the simulation's end); the whole file where the
    summary lacks them or is not one silowf writes."""
    out: dict[str, float | None] = {"orifice_phi_mean": None, "orifice_vz_mean_m_per_s": None,
                                    "orifice_Ozz_mean": None}
    path = run_dir / ORIFICE_CSV
    if not path.is_file():
        return out
    try:
        df = pd.read_csv(path)
    except (OSError, ValueError, pd.errors.ParserError):
        return out
    if "time_s" in df.columns and summary:
        try:
            typed = RunSummary.from_json(summary, run_dir / SUMMARY)
            t0, t1 = typed.open_time_s, typed.discharge_end_s
        except InputError:
            t0 = t1 = None
        sel = np.ones(len(df), dtype=bool)
        t = pd.to_numeric(df["time_s"], errors="coerce").to_numpy()
        if isinstance(t0, (int, float)) and math.isfinite(t0):
            sel &= t >= t0
        if isinstance(t1, (int, float)) and math.isfinite(t1):
            sel &= t <= t1
        if sel.any():
            df = df[sel]
    for col, key in (("phi", "orifice_phi_mean"), ("vz_m_per_s", "orifice_vz_mean_m_per_s"),
                     ("Ozz", "orifice_Ozz_mean")):
        if col in df.columns:
            v = pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float)
            v = v[np.isfinite(v)]
            out[key] = float(v.mean()) if v.size else None
    return out


def _scalar(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, (dict, list, tuple)):
        return None
    return v


def rows(campaign: Campaign, store: Store, states: dict[str, RunState] | None = None) -> list[dict[str, Any]]:
    states = states or store.states(campaign)
    out = []
    for r in campaign.runs:
        st = states[r.run_id]
        s = st.summary or {}
        row: dict[str, Any] = {"run_id": r.run_id, "case_id": r.case_id, "case_index": r.case_index,
                               "repeat": r.repeat, "seed": r.seed, "sweep": r.sweep, "label": r.label,
                               "status": st.state,
                               "error": st.error if st.state in ("failed", "interrupted") else None}
        for k in campaign.param_keys:
            row[k] = r.params.get(k)
        row.update(r.derived)
        fin = st.state == "finished"
        for k in RESULT_COLUMNS:
            row[k] = _scalar(s.get(k)) if (fin or k in ("engine", "engine_version", "silowf_version",
                                                        "started_unix", "ranks", "wall_time_s", "cpu_time_s")) \
                else None
        if fin:
            row.update(orifice_means(store.run_dir(r.run_id), s))
        row["run_dir"] = str(Path("runs") / r.run_id)
        out.append(row)
    return out


def table(campaign: Campaign, store: Store, states: dict[str, RunState] | None = None) -> pd.DataFrame:
    # a swept top-level key (e.g. ``engine``) is also a result column: keep one column of each name
    cols = list(dict.fromkeys(ID_COLUMNS + list(campaign.param_keys) + DERIVED_COLUMNS + RESULT_COLUMNS
                              + ["run_dir"]))
    df = pd.DataFrame(rows(campaign, store, states), columns=cols)
    # A swept column mixing numbers and strings ("5 d*", 0.012) is kept as text so every format can hold it.
    for k in campaign.param_keys:
        vals = [v for v in df[k] if v is not None and not (isinstance(v, float) and math.isnan(v))]
        if vals and not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
            df[k] = [None if v is None or (isinstance(v, float) and math.isnan(v)) else
                     (v if isinstance(v, str) else _text(v)) for v in df[k]]
            df[k] = df[k].astype(object)
        elif vals:
            df[k] = pd.to_numeric(df[k], errors="coerce")
    for c in ("initial_flow_rate_grains_per_s", "peak_flow_rate_grains_per_s", "flow_rate_ratio",
              "packing_fraction_settled", "orifice_phi_mean", "orifice_vz_mean_m_per_s", "orifice_Ozz_mean",
              "wall_time_s", "cpu_time_s", "discharge_duration_s", "started_unix", "finished_unix"):
        df[c] = pd.to_numeric(df[c], errors="coerce").astype(float)
    for c in ("n_grains_inserted", "n_grains_discharged", "ranks"):
        df[c] = pd.to_numeric(df[c], errors="coerce").astype("Int64")
    for c in ("flow_rate_classification", "end_reason", "engine", "engine_version", "silowf_version", "error",
              "sweep", "label"):
        df[c] = df[c].astype(object).where(df[c].notna(), None)
    for c in ("classification_reliable", "clogged"):
        df[c] = df[c].astype("boolean")
    return df


def _text(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)
    return str(v)


def write(campaign: Campaign, store: Store, states: dict[str, RunState] | None = None,
          parquet: bool = True) -> tuple[Path, Path | None, pd.DataFrame]:
    """Rebuild the table from disk and write summary.csv (+ summary.parquet) atomically."""
    df = table(campaign, store, states)
    csv = store.root / "summary.csv"
    with atomic.atomic_path(csv) as tmp:
        df.to_csv(tmp, index=False, float_format="%.10g")
    pq = None
    if parquet:
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            parquet = False
    if parquet:
        pq = store.root / "summary.parquet"
        with atomic.atomic_path(pq) as tmp:
            df.to_parquet(tmp, index=False)
    return csv, pq, df
