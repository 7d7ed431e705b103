"""The LAMMPS engine's raw dumps (``raw/``) → the LIGGGHTS column layout of ``dumps/columns.json``.

LAMMPS writes ``dumps/timeseries.txt`` and ``dumps/grains.dump`` itself; contacts, wall contacts and rod
bodies are written raw and converted by :func:`convert_raw_dumps` when the child has finished.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ...rundir import DUMP_DIR, DUMP_FILES, LAMMPS_PLAN, LAMMPS_RAW_DIR, LAMMPS_RAW_FILES



def _read_frames(path: Path):
    """Yield (step, names, rows (n, k) float array, box lines) of a LAMMPS text dump; a cut last frame is
    dropped."""
    with open(path) as f:
        lines = f.read().split("\n")
    i, n_lines = 0, len(lines)
    while i < n_lines:
        if not lines[i].startswith("ITEM: TIMESTEP"):
            i += 1
            continue
        try:
            step = int(lines[i + 1])
            n = int(lines[i + 3])
            box = lines[i + 4:i + 8]
            names = lines[i + 8].split()[2:]
        except (IndexError, ValueError):
            return
        start = i + 9
        if start + n > n_lines or (n and len(lines[start + n - 1].split()) != len(names)):
            return
        rows = np.array([ln.split() for ln in lines[start:start + n]], dtype=float).reshape(n, len(names))
        yield step, names, rows, box
        i = start + n


def _write_local(f, step: int, box: list[str], header: list[str], rows: np.ndarray, int_cols: set[int]):
    f.write(f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ENTRIES\n{len(rows)}\n")
    f.write("\n".join(box) + "\n")
    f.write("ITEM: ENTRIES " + " ".join(header) + "\n")
    for r in rows:
        f.write(" ".join(str(int(v)) if k in int_cols else f"{v:.9g}" for k, v in enumerate(r)) + "\n")


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a.T
    w2, x2, y2, z2 = b.T
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], axis=1)


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (n, 3) by unit quaternions q (n, 4) (w, x, y, z)."""
    w, u = q[:, :1], q[:, 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


#: body-frame rotations taking the template's x axis onto principal axis k (x, y, z)
_X_TO_AXIS = np.array([[1.0, 0.0, 0.0, 0.0], [math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)],
                       [math.sqrt(0.5), 0.0, -math.sqrt(0.5), 0.0]])


def body_rows(raw: dict[str, np.ndarray]) -> np.ndarray:
    """LIGGGHTS body rows (``silowf.engines.columns.BODY_COLUMNS``) from ``compute rigid/local`` columns.

    LAMMPS' body frame is the principal frame of the inertia tensor; the rod axis is its principal axis of
    least inertia. The quaternion is re-based so that, as in LIGGGHTS, it rotates the template's x axis
    (the rod axis) onto the rod's axis in space; ``ax ay az`` is that axis.
    """
    q = np.stack([raw["quatw"], raw["quati"], raw["quatj"], raw["quatk"]], axis=1)
    inertia = np.stack([raw["inertiax"], raw["inertiay"], raw["inertiaz"]], axis=1)
    k = np.argmin(inertia, axis=1)
    q2 = _quat_mul(q, _X_TO_AXIS[k])
    q2 /= np.linalg.norm(q2, axis=1, keepdims=True)
    axis = _rotate(q2, np.tile([1.0, 0.0, 0.0], (len(q2), 1)))
    return np.column_stack([raw["mol"], raw["x"], raw["y"], raw["z"], raw["vx"], raw["vy"], raw["vz"],
                            raw["omegax"], raw["omegay"], raw["omegaz"], q2, raw["mass"], axis])


_RAW_BODY_COLS = ["id", "mol", "mass", "x", "y", "z", "vx", "vy", "vz", "omegax", "omegay", "omegaz",
                  "quatw", "quati", "quatj", "quatk", "inertiax", "inertiay", "inertiaz"]


def convert_raw_dumps(run_dir: str | Path, remove_raw: bool = True) -> list[Path]:
    """Convert ``raw/*.dump`` into ``dumps/bodies.dump``, ``dumps/contacts.dump`` and
    ``dumps/wall_contacts.dump`` with the LIGGGHTS columns of ``dumps/columns.json``. Returns the files
    written. Frames cut short by a killed run are dropped."""
    run_dir = Path(run_dir)
    raw, out_dir = run_dir / LAMMPS_RAW_DIR, run_dir / DUMP_DIR
    plan = json.loads((run_dir / LAMMPS_PLAN).read_text())
    rim = plan["rim"]
    rods = plan["multisphere"]
    written: list[Path] = []

    rb = raw / LAMMPS_RAW_FILES["bodies"]
    if rb.is_file():
        out = out_dir / DUMP_FILES["bodies"]
        header = ["c_body_id_multisphere"] + [f"c_body_{p}[{k}]" for p, n in
                                              (("xcm", 3), ("vcm", 3), ("omega", 3), ("quat", 4))
                                              for k in range(1, n + 1)]
        header += ["c_body_masstotal"] + [f"c_body_ex_space[{k}]" for k in (1, 2, 3)]
        with open(out, "w") as f:
            for step, _names, rows, box in _read_frames(rb):
                d = {name: rows[:, j] for j, name in enumerate(_RAW_BODY_COLS)}
                _write_local(f, step, box, header, body_rows(d) if len(rows) else np.zeros((0, 18)), {0})
        written.append(out)

    ra = raw / LAMMPS_RAW_FILES["atoms"]
    atoms: dict[int, tuple[np.ndarray, list[str], list[str]]] = {}
    if ra.is_file():
        for step, names, rows, box in _read_frames(ra):
            atoms[step] = (rows, names, box)

    rc = raw / LAMMPS_RAW_FILES["contacts"]
    if rc.is_file() and atoms:
        out = out_dir / DUMP_FILES["contacts"]
        n_cols = 17 if rods else 15
        header = [f"c_contacts[{k}]" for k in range(1, n_cols + 1)]
        ints = {6, 7, 8} | ({15, 16} if rods else set())
        with open(out, "w") as f:
            for step, _names, rows, box in _read_frames(rc):
                if step not in atoms:
                    continue
                arows, anames, _ = atoms[step]
                col = {n: k for k, n in enumerate(anames)}
                ids = arows[:, col["id"]].astype(np.int64)
                order = np.argsort(ids)
                pos = arows[:, [col["x"], col["y"], col["z"]]]
                rad = arows[:, col["radius"]]
                mol = arows[:, col["mol"]] if "mol" in col else ids.astype(float)

                def at(idv, ids=ids, order=order):
                    return order[np.searchsorted(ids[order], idv)]
                if len(rows):
                    ii, jj = at(rows[:, 0].astype(np.int64)), at(rows[:, 1].astype(np.int64))
                    dist, fn = rows[:, 2], rows[:, 3]
                    ft, dx = rows[:, 4:7], rows[:, 7:10]
                    nrm = dx / dist[:, None]
                    force = fn[:, None] * nrm + ft
                    delta = rad[ii] + rad[jj] - dist
                    cp = pos[ii] - (rad[ii] - 0.5 * delta)[:, None] * nrm
                    cols = [pos[ii], pos[jj], rows[:, 0:2], np.zeros((len(rows), 1)), force, cp]
                    if rods:
                        cols.append(np.column_stack([mol[ii], mol[jj]]))
                    table = np.column_stack(cols)
                else:
                    table = np.zeros((0, n_cols))
                _write_local(f, step, box, header, table, ints)
        written.append(out)

    if atoms and "wall_contacts" in plan["measure"]:
        out = out_dir / DUMP_FILES["wall_contacts"]
        header = [f"c_wall_contacts[{k}]" for k in range(1, 13)]
        with open(out, "w") as f:
            for step in sorted(atoms):
                arows, names, box = atoms[step]
                col = {n: k for k, n in enumerate(names)}
                pos = arows[:, [col["x"], col["y"], col["z"]]]
                ids = arows[:, col["id"]]
                parts = []
                for mesh, fix in ((0, "f_plate"), (1, "f_plug")):
                    if f"{fix}[1]" not in col:
                        continue
                    on = np.flatnonzero(arows[:, col[f"{fix}[1]"]] > 0)
                    frc = arows[on][:, [col[f"{fix}[{k}]"] for k in (2, 3, 4)]]
                    cp = arows[on][:, [col[f"{fix}[{k}]"] for k in (5, 6, 7)]]
                    parts.append(np.column_stack([cp, pos[on], np.full(len(on), mesh), np.full(len(on), -1),
                                                  ids[on], frc]))
                if "d2_rim[7]" in col:
                    on = np.flatnonzero(arows[:, col["d2_rim[7]"]] > 0)
                    p = pos[on]
                    rxy = np.hypot(p[:, 0], p[:, 1])
                    cp = np.column_stack([rim["radius"] * p[:, 0] / rxy, rim["radius"] * p[:, 1] / rxy,
                                          np.zeros(len(on))])
                    frc = arows[on][:, [col[f"d2_rim[{k}]"] for k in (4, 5, 6)]]
                    parts.append(np.column_stack([cp, p, np.zeros(len(on)), np.full(len(on), -1), ids[on], frc]))
                table = np.concatenate(parts) if parts else np.zeros((0, 12))
                _write_local(f, step, box, header, table, {6, 7, 8})
        written.append(out)
    if remove_raw:
        for p in raw.glob("*.dump"):
            p.unlink()
    return written
