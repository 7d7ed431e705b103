"""Child process of ``engine: reference``: runs the prepared scene and writes the engine file contract.

``python -m silowf.engines.reference.child RUN_DIR [THREADS]`` reads ``RUN_DIR/scene.resolved.json`` and writes
``dumps/timeseries.txt``, ``dumps/grains.dump`` (one pseudo-atom per grain, ``mol`` = grain id),
``dumps/bodies.dump`` (rods), ``dumps/contacts.dump`` and ``dumps/wall_contacts.dump`` (when measured)
in LAMMPS text-dump format, and prints the ``SILOWF_*`` lines and thermo rows the runner reads
(see :mod:`silowf.engines.base`). A separate process keeps the runner's time limits and kills working.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import IO

import numpy as np

from ...reference.driver import run_silo
from ...reference.params import MODEL_REVISION, ContactModel, RefParams, SiloGeometry
from ...rundir import COLUMNS_NAME, DUMP_DIR, DUMP_FILES, RESOLVED_NAME
from ..columns import BODY_COLUMNS, CONTACT_COLUMNS_MS, WALL_CONTACT_COLUMNS, columns_record
from ...resolved import ResolvedRecord, load_resolved

ATOM_COLUMNS = ["id", "mol", "type", "x", "y", "z", "vx", "vy", "vz", "omegax", "omegay", "omegaz", "radius",
                "mass"]


def params_from_resolved(res: ResolvedRecord) -> tuple[RefParams, SiloGeometry]:
    """Engine parameters and geometry from ``scene.resolved.json`` (the same numbers as the decks); the
    contact-model revision from ``deck.contact_model`` (a reference run's record), else MODEL_REVISION."""
    g, c, s = res.grains, res.contact, res.silo
    p = RefParams(d=g.diameter_m, L=g.length_m, density=g.density_kg_m3, kn=c.kn_N_per_m,
                  kt=c.kt_N_per_m, gamman_gg=c.gamman_grain_grain_per_s,
                  gamman_gw=c.gamman_grain_wall_per_s, gammat_gg=c.gamman_grain_grain_per_s,
                  gammat_gw=c.gamman_grain_wall_per_s, mu_gg=c.friction, mu_gw=c.wall_friction,
                  dt=res.time.dt_s, g=res.gravity_m_per_s2, e_n=c.restitution,
                  t_c=res.time.contact_time_s,
                  contact_model=ContactModel(res.deck.get("contact_model", MODEL_REVISION)))
    geo = SiloGeometry(R_silo=s.diameter_m / 2.0, R_orifice=s.orifice_diameter_m / 2.0, plug=True,
                       z_remove=res.deck["counter_z_m"] - 2.0 * g.length_m)
    return p, geo


def _write_frame(f: IO[str], step: int, names: list[str], rows: np.ndarray, atoms: bool, box: list) -> None:
    f.write(f"ITEM: TIMESTEP\n{step}\n")
    f.write(f"ITEM: NUMBER OF {'ATOMS' if atoms else 'ENTRIES'}\n{len(rows)}\n")
    f.write("ITEM: BOX BOUNDS ff ff ff\n" + "".join(f"{lo!r} {hi!r}\n" for lo, hi in box))
    f.write(f"ITEM: {'ATOMS' if atoms else 'ENTRIES'} {' '.join(names)}\n")
    if len(rows):
        np.savetxt(f, rows, fmt="%.10g")


class Writer:
    """Writes the engine file contract from the driver's frames."""

    def __init__(self, run_dir: Path, res: ResolvedRecord, p: RefParams):
        self.res, self.p = res, p
        scene = res.scene
        self.measure = set(scene["measure"])
        self.rod = res.grains.shape == "rod"
        self.ts_every = float(scene["time"]["timeseries_interval"])
        self.dump_every = float(scene["time"]["dump_interval"])
        d = run_dir / DUMP_DIR
        d.mkdir(exist_ok=True)
        self.ts = open(d / DUMP_FILES["timeseries"], "w")
        self.ts.write("# time_s discharged_mass_kg discharged_count basal_force_N n_atoms ke_J\n")
        self.files: dict[str, IO[str]] = {}
        if "grains" in self.measure:
            self.files["grains"] = open(d / DUMP_FILES["grains"], "w")
            if self.rod:
                self.files["bodies"] = open(d / DUMP_FILES["bodies"], "w")
        if "contacts" in self.measure or "wall_contacts" in self.measure:
            self.files["contacts"] = open(d / DUMP_FILES["contacts"], "w")
            self.files["wall_contacts"] = open(d / DUMP_FILES["wall_contacts"], "w")
            if "grains" not in self.measure:  # wall contacts map through the pseudo-atom dump
                self.files["grains"] = open(d / DUMP_FILES["grains"], "w")
        cols = columns_record(multisphere=True)  # contacts carry the body ids, spheres too
        (d / COLUMNS_NAME).write_text(json.dumps(cols, indent=1) + "\n")
        R = res.silo.diameter_m / 2 + 3 * p.d
        self.box = [(-R, R), (-R, R), (res.deck["counter_z_m"] - 2 * p.L, res.silo.height_m + p.L)]
        self.next_dump: float | None = None
        self.phase = ""
        self.settled_printed = False

    def __call__(self, fr: dict) -> None:
        t = fr["time"]
        step = int(round(t / self.p.dt))
        if fr["phase"] != self.phase:
            if fr["phase"] == "discharge":
                print(f"SILOWF_SETTLED time={self._t_open!r} ke={fr['kinetic_energy']!r}")
                print("SILOWF_PHASE open")
                self.next_dump = -math.inf
            self.phase = fr["phase"]
            print(f"SILOWF_PHASE {self.phase}", flush=True)
        if self.phase == "settle":
            self._t_open = t
        # the driver calls back every timeseries_interval (rounded to whole steps): one row per call.
        # basal_force_N is the plate's load (rim included, plug not), as the LIGGGHTS and LAMMPS decks record
        fb = fr["basal_force_components"]["plate"]
        self.ts.write(f"{t!r} {fr['discharged_mass']!r} {fr['n_discharged']} {fb!r} "
                      f"{fr['n_grains']} {fr['kinetic_energy']!r}\n")
        print(f"{step} {t!r} {fr['n_grains']} {fr['kinetic_energy']!r} {fr['discharged_mass']!r}", flush=True)
        if self.next_dump is not None and t >= self.next_dump - 0.5 * self.ts_every:
            self._dump(step, fr)
            self.next_dump = t + self.dump_every

    def _dump(self, step: int, fr: dict) -> None:
        ids = fr["ids"].astype(np.int64) + 1
        x, v, w = fr["positions"], fr["velocities"], fr["angular_velocities"]
        n = len(ids)
        m = np.full(n, self.p.mass)
        if "grains" in self.files:
            rows = np.column_stack([ids, ids, np.ones(n), x, v, w, np.full(n, self.p.d / 2), m])
            _write_frame(self.files["grains"], step, ATOM_COLUMNS, rows, True, self.box)
        if "bodies" in self.files:
            rows = np.column_stack([ids, x, v, w, fr["quaternions"], m, fr["axes"]])
            _write_frame(self.files["bodies"], step, BODY_COLUMNS, rows, False, self.box)
        if "contacts" in self.files:
            c = fr["engine"].contacts()
            i = np.asarray(c["i"], np.int64)
            j = np.asarray(c["j"], np.int64)
            pos = dict(zip(fr["ids"].astype(np.int64), x))
            pair = j >= 0
            xi = np.array([pos[k] for k in i[pair]]).reshape(-1, 3)
            xj = np.array([pos[k] for k in j[pair]]).reshape(-1, 3)
            F, C = np.asarray(c["force"]).reshape(-1, 3), np.asarray(c["contact_point"]).reshape(-1, 3)
            rows = np.column_stack([xi, xj, i[pair] + 1, j[pair] + 1, np.zeros(pair.sum()), F[pair], C[pair],
                                    i[pair] + 1, j[pair] + 1])
            _write_frame(self.files["contacts"], step, CONTACT_COLUMNS_MS, rows, False, self.box)
            wall = ~pair
            xw = np.array([pos[k] for k in i[wall]]).reshape(-1, 3)
            kind = np.asarray(c["wall"])[wall]
            rows = np.column_stack([C[wall], xw, kind, np.zeros(wall.sum()), i[wall] + 1, F[wall]])
            _write_frame(self.files["wall_contacts"], step, WALL_CONTACT_COLUMNS, rows, False, self.box)
        for f in self.files.values():
            f.flush()

    def close(self) -> None:
        self.ts.close()
        for f in self.files.values():
            f.close()


def main(argv: list[str]) -> int:
    run_dir = Path(argv[0])
    threads = int(argv[1]) if len(argv) > 1 else 1
    res = load_resolved(run_dir / RESOLVED_NAME)
    p, geo = params_from_resolved(res)
    scene = res.scene
    tspec = scene["time"]
    w = Writer(run_dir, res, p)
    print("SILOWF_PHASE fill", flush=True)
    try:
        out = run_silo(p, geo, res.grains.count, seed=int(scene["seed"]),
                       settle_ke_threshold=float(tspec["settle_ke_per_grain"]),
                       max_time=float(tspec["max_settle_time"]) + float(tspec["max_discharge_time"]),
                       max_settle_time=float(tspec["max_settle_time"]),
                       max_discharge_time=float(tspec["max_discharge_time"]),
                       output_every=float(tspec["timeseries_interval"]),
                       stall_time=float(tspec["clog_time"]), callback=w, threads=threads,
                       fill_kwargs={"height": res.grains.insert_height_m,
                                    "z_bottom": 0.5 * p.L})
    except (ValueError, RuntimeError) as e:
        print(f"ERROR: reference engine: {e}", flush=True)
        return 1
    finally:
        w.close()
    if out["reason"] == "clogged":
        print(f"SILOWF_STOPPED time={out['t_end']!r}")
    eng = out["engine"]
    print(f"SILOWF_DONE time={out['t_end']!r} atoms={eng.n} discharged={out['discharged_mass']!r}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
