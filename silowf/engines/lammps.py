"""The LAMMPS engine: the same scenes and the same run directory as LIGGGHTS, through the PyPI ``lammps``
module (``pip install lammps mpich``; see ``docs/lammps.md``).

* **MPI runtime.** The wheel's ``liblammps.so`` needs ``libmpi.so.12``, which the PyPI ``mpich`` wheel
  installs under the environment's ``lib/``. Setting ``LD_LIBRARY_PATH`` from Python is too late, so
  :func:`load_mpi_runtime` loads that library with ``RTLD_GLOBAL`` before ``lammps`` is imported; users
  never set anything.
* **Child process.** Each simulation runs in a child Python process (:mod:`silowf.engines.lammps_child`):
  an error inside a LAMMPS wall fix can abort the whole process (``terminate called …``), and a child
  gives the runner the same streamed output, wall-time/hang limits and clean kills as for LIGGGHTS.
* **Input.** :func:`render_input` writes ``in.silo`` (LAMMPS commands in ``# @block`` sections, from
  ``templates/lammps/``), ``rod.mol`` for rods, ``lammps_plan.json`` (the numbers the child's phase loop
  needs), ``scene.resolved.json`` and ``dumps/columns.json``. Only numbers reach the input.
* **Output.** LAMMPS writes ``dumps/timeseries.txt`` and ``dumps/grains.dump`` itself; contacts, wall
  contacts and rod bodies are written raw (``raw/``) and converted by :func:`convert_raw_dumps` into the
  LIGGGHTS column layout of ``dumps/columns.json`` when the child has finished.

:func:`lammps_info` (used by ``silowf doctor``) reports the LAMMPS version and installed packages.
"""

from __future__ import annotations

import ctypes
import functools
import importlib.metadata
import importlib.util
import json
import math
import os
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import EngineNotAvailable, InputError

DECK_NAME = "in.silo"
PLAN_NAME = "lammps_plan.json"
RAW_DIR = "raw"
LOG_NAME = "log.lammps"
#: LAMMPS packages the silo input uses.
REQUIRED_PACKAGES = ("GRANULAR", "RIGID", "EXTRA-FIX")
#: Styles the silo input uses (category, name).
REQUIRED_STYLES = (("pair", "granular"), ("fix", "wall/gran"), ("fix", "wall/gran/region"),
                   ("fix", "rigid/small"), ("fix", "external"), ("fix", "evaporate"), ("fix", "property/atom"),
                   ("compute", "rigid/local"), ("compute", "ke/rigid"), ("compute", "pair/local"),
                   ("compute", "property/local"))
#: Thickness of the region disk that carries the base plate's face, in grain diameters: negligible, so
#: that the orifice cylinder's side (kept only within the disk) never acts on a grain.
PLATE_THICKNESS_D = 1e-12


# ---------------------------------------------------------------------------------------------------
# MPI runtime and the lammps module


def mpi_library_path() -> Path | None:
    """``libmpi.so.12`` of the PyPI ``mpich`` wheel, or None if that wheel is not installed."""
    try:
        files = importlib.metadata.files("mpich") or []
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in files:
        if str(f).endswith("libmpi.so.12"):
            p = Path(f.locate()).resolve()
            if p.is_file():
                return p
    return None


_MPI_HANDLE: ctypes.CDLL | None = None


def load_mpi_runtime() -> Path | None:
    """Load the mpich wheel's libmpi globally so that ``liblammps.so`` resolves against it.

    Returns the library's path (None if no mpich wheel is installed: then a system libmpi.so.12 on the
    loader path, if any, is used). Safe to call more than once.
    """
    global _MPI_HANDLE
    path = mpi_library_path()
    if path is not None and _MPI_HANDLE is None:
        _MPI_HANDLE = ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
    return path


def import_lammps():
    """The ``lammps`` module, importable and loadable, or EngineNotAvailable saying how to install it."""
    if importlib.util.find_spec("lammps") is None:
        raise EngineNotAvailable("engine: LAMMPS is not installed; install it with "
                                 "'pip install \"lammps>=2025.7.22\" mpich' (or pip install 'silowf[lammps]')")
    load_mpi_runtime()
    try:
        import lammps
    except (ImportError, OSError) as e:  # pragma: no cover - broken installs
        raise EngineNotAvailable(f"engine: the lammps module cannot be loaded ({e}); "
                                 "install the MPI runtime with 'pip install mpich'") from None
    return lammps


@dataclass(frozen=True)
class LammpsInfo:
    """What ``silowf doctor`` reports about the LAMMPS module."""

    module: str
    version: str
    version_date: int
    packages: list[str] = field(default_factory=list)
    mpi_library: str | None = None
    missing_packages: list[str] = field(default_factory=list)
    missing_styles: list[str] = field(default_factory=list)


def _version_string(date: int) -> str:
    import datetime
    try:
        return datetime.datetime.strptime(str(date), "%Y%m%d").strftime("%-d %b %Y")
    except ValueError:
        return str(date)


@functools.lru_cache(maxsize=1)
def _info_in_child() -> dict[str, Any]:
    from ..process import run_probe
    code = ("import json,sys; from silowf.engines.lammps import _probe; print('SILOWF_INFO '+json.dumps(_probe()))")
    try:  # in a temporary folder: nothing is written, or imported, from the caller's folder
        out = run_probe([sys.executable, "-c", code], timeout_s=120, env=_child_env())
    except (OSError, subprocess.TimeoutExpired) as e:
        raise EngineNotAvailable(f"engine: cannot start LAMMPS ({e})") from None
    for line in out.stdout.splitlines():
        if line.startswith("SILOWF_INFO "):
            return json.loads(line[len("SILOWF_INFO "):])
    tail = (out.stderr or out.stdout).strip().splitlines()[-3:]
    raise EngineNotAvailable(f"engine: LAMMPS does not start: {' | '.join(tail) or out.returncode}")


def _probe() -> dict[str, Any]:
    lammps = import_lammps()
    lmp = lammps.lammps(cmdargs=["-screen", "none", "-log", "none", "-nocite"])
    try:
        pkgs = list(lmp.installed_packages)
        missing_styles = [f"{cat} {name}" for cat, name in REQUIRED_STYLES if not lmp.has_style(cat, name)]
        return {"module": lammps.__file__, "version_date": int(lmp.version()), "packages": pkgs,
                "mpi_library": str(mpi_library_path()) if mpi_library_path() else None,
                "missing_styles": missing_styles}
    finally:
        lmp.close()


def lammps_info() -> LammpsInfo:
    """Version and installed packages of the ``lammps`` module (probed once, in a child process).

    Raises EngineNotAvailable if the module is missing or cannot start. ``missing_packages`` /
    ``missing_styles`` list what the silo input needs and this build lacks (empty when usable).
    """
    if importlib.util.find_spec("lammps") is None:
        import_lammps()  # raises with the install hint
    d = _info_in_child()
    return LammpsInfo(module=d["module"], version=_version_string(d["version_date"]),
                      version_date=d["version_date"], packages=d["packages"], mpi_library=d["mpi_library"],
                      missing_packages=[p for p in REQUIRED_PACKAGES if p not in d["packages"]],
                      missing_styles=d["missing_styles"])


def mpiexec_path() -> str | None:
    """The mpich wheel's ``mpiexec`` (beside this Python), for ranks > 1."""
    cands = [Path(sys.executable).parent / "mpiexec", Path(sys.prefix) / "bin" / "mpiexec"]
    lib = mpi_library_path()
    if lib is not None:
        cands.append(lib.parent.parent / "bin" / "mpiexec")
    for c in cands:
        if c.is_file() and os.access(c, os.X_OK):
            return str(c)
    return None


def _child_env() -> dict[str, str]:
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.setdefault("OMP_NUM_THREADS", "1")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def child_command(run_dir: Path, ranks: int = 1) -> list[str]:
    """argv of the child that runs ``run_dir``'s input (never through a shell)."""
    argv = [sys.executable, "-u", "-m", "silowf.engines.lammps_child", str(run_dir)]
    if ranks <= 1:
        return argv
    launcher = mpiexec_path()
    if launcher is None:
        raise EngineNotAvailable(f"--np {ranks}: the mpich wheel's mpiexec was not found; "
                                 "'pip install mpich' or run with --np 1")
    return [launcher, "-n", str(ranks), *argv]


# ---------------------------------------------------------------------------------------------------
# Input


def input_context(scene, ranks: int = 1) -> dict[str, Any]:
    """Template context for ``templates/lammps/``: the LIGGGHTS deck's numbers plus LAMMPS-specific ones."""
    from ..render import deck_context, DUMP_DIR
    from ..scene import resolve, rod_inertia

    ctx = deck_context(scene, ranks=ranks)
    res = resolve(scene)
    g, c = res["grains"], res["contact"]
    d, L, m = g["diameter_m"], g["length_m"], g["mass_kg"]
    multisphere = ctx["multisphere"]
    n_sph = g["spheres_per_rod"] if multisphere else 1
    kn, kt, e = c["kn_N_per_m"], c["kt_N_per_m"], c["restitution"]

    def model(mu: float) -> str:
        tang = f"tangential linear_history {kt!r} 1.0 {mu!r}" if mu > 0 else "tangential linear_nohistory 1.0 0.0"
        return f"hooke {kn!r} {e!r} damping coeff_restitution {tang}"

    half = max(L / 2.0, d / 2.0)
    ins = ctx["insert"]
    # LIGGGHTS inserts whole grains inside the region (all_in yes); LAMMPS places centres (of mass), so
    # the centres' region is the LIGGGHTS region shrunk by the grain's half extent.
    insert = {"radius": ins["radius"] - (half - 0.5 * d), "zlo": max(ins["zlo"], half + 0.05 * d),
              "zhi": ins["zhi"] - half}
    insert["zhi"] = max(insert["zhi"], insert["zlo"] + d)
    if insert["radius"] <= 0:
        raise InputError("silo.diameter: no room to insert the grains; make the silo wider")
    counter_z = ctx["counter_z"]
    run_dir_files = {
        "timeseries": f"{DUMP_DIR}/timeseries.txt", "grains": f"{DUMP_DIR}/grains.dump",
        "molecule": "rod.mol", "rigid_infile": "rigid_bodies.txt",
        "raw_atoms": f"{RAW_DIR}/atoms.dump", "raw_contacts": f"{RAW_DIR}/contacts.dump",
        "raw_bodies": f"{RAW_DIR}/bodies.dump"}
    ctx.update(
        pair_model=model(c["friction"]),
        wall_model=model(c["wall_friction"]),
        diameter=d,
        plate_radius=ctx["silo_radius"] + 2.0 * d,
        plate_thickness=PLATE_THICKNESS_D * d,
        hole_zlo=ctx["box"]["zlo"] - 10.0 * L, hole_zhi=ctx["box"]["zhi"] + 10.0 * L,
        insert=insert,
        overlap=d * 1.0001,
        maxtry=10000,
        n_spheres=n_sph,
        n_atoms_total=g["count"] * n_sph,
        delete_z=counter_z - 0.5 * L - 0.5 * d,
        comm_cutoff=L + 2.0 * ctx["neighbor_skin"] + d,
        files=run_dir_files,
    )
    if multisphere:
        half_axis = (L - d) / 2.0
        ctx["sphere_x"] = [(-half_axis + 2.0 * half_axis * k / (n_sph - 1)) for k in range(n_sph)]
        ctx["sphere_mass"] = m / n_sph
        i_ax, i_perp = rod_inertia(d, L, g["density_kg_m3"])
        ctx["inertia_axial"], ctx["inertia_perp"] = i_ax, i_perp
    return ctx


def _plan(ctx: dict[str, Any], res: dict[str, Any]) -> dict[str, Any]:
    """Numbers the child's phase loop needs (no strings from the scene)."""
    c = res["contact"]
    g = res["grains"]
    plan = {
        "multisphere": ctx["multisphere"],
        "n_grains": g["count"], "n_spheres": ctx["n_spheres"],
        "chunk_steps": ctx["chunk_steps"], "settle_chunks": ctx["settle_chunks"],
        "settle_ke_total": ctx["settle_ke_total"],
        "open_steps": ctx["open_steps_down"] + ctx["open_steps_side"],
        "discharge_chunks": ctx["discharge_chunks"], "clog_chunks": ctx["clog_chunks"],
        "dt": ctx["dt"],
        "rim": {"radius": ctx["orifice_radius"], "grain_radius": g["diameter_m"] / 2.0,
                "kn": c["kn_N_per_m"], "kt": c["kt_N_per_m"] if c["wall_friction"] > 0 else 0.0,
                "eta_n": g["mass_kg"] * c["gamman_grain_wall_per_s"],
                "eta_t": g["mass_kg"] * c["gamman_grain_wall_per_s"] if c["wall_friction"] > 0 else 0.0,
                "mu": c["wall_friction"], "dt": ctx["dt"]},
        "rigid": None,
        "measure": list(ctx["measure"]),
        "files": ctx["files"],
    }
    if ctx["multisphere"]:
        plan["rigid"] = {"mass": g["mass_kg"], "inertia_axial": ctx["inertia_axial"],
                         "inertia_perp": ctx["inertia_perp"], "n_spheres": ctx["n_spheres"]}
    return plan


def render_input(scene, directory: str | Path, ranks: int = 1) -> dict[str, Any]:
    """Write the LAMMPS input and its companions into ``directory``; return the resolved dict."""
    from ..render import (BODY_COLUMNS, CONTACT_COLUMNS, CONTACT_COLUMNS_MS, DUMP_DIR, RESOLVED_NAME,
                          WALL_CONTACT_COLUMNS, _environment)
    from ..scene import canonical_scene, resolve

    directory = Path(directory)
    ctx = input_context(scene, ranks=ranks)
    res = resolve(scene)
    env = _environment()
    text = env.get_template("lammps/silo.in.j2").render(**ctx)
    directory.mkdir(parents=True, exist_ok=True)
    (directory / DUMP_DIR).mkdir(exist_ok=True)
    (directory / RAW_DIR).mkdir(exist_ok=True)
    if ctx["multisphere"]:
        (directory / ctx["files"]["molecule"]).write_text(env.get_template("lammps/rod.mol.j2").render(**ctx))
    columns = {"bodies": BODY_COLUMNS,
               "contacts": CONTACT_COLUMNS_MS if ctx["multisphere"] else CONTACT_COLUMNS,
               "wall_contacts": WALL_CONTACT_COLUMNS}
    (directory / DUMP_DIR / "columns.json").write_text(json.dumps(columns, indent=1) + "\n")
    resolved = {"scene": canonical_scene(scene), "scene_hash": ctx["scene_hash"], **res,
                "deck": {"dt_s": ctx["dt"], "chunk_steps": ctx["chunk_steps"], "ts_every": ctx["ts_every"],
                         "dump_every": ctx["dump_every"], "counter_z_m": ctx["counter_z"],
                         "engine_seeds": ctx["seeds"], "ranks": ranks, "engine": "lammps"}}
    (directory / RESOLVED_NAME).write_text(json.dumps(resolved, indent=1) + "\n")
    (directory / PLAN_NAME).write_text(json.dumps(_plan(ctx, res), indent=1) + "\n")
    (directory / DECK_NAME).write_text(text)
    return resolved


# ---------------------------------------------------------------------------------------------------
# Raw dumps → the LIGGGHTS column layout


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
    """LIGGGHTS body rows (``render.BODY_COLUMNS``) from ``compute rigid/local`` columns.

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
    from ..render import DUMP_DIR

    run_dir = Path(run_dir)
    raw, out_dir = run_dir / RAW_DIR, run_dir / DUMP_DIR
    plan = json.loads((run_dir / PLAN_NAME).read_text())
    rim = plan["rim"]
    rods = plan["multisphere"]
    written: list[Path] = []

    rb = raw / "bodies.dump"
    if rb.is_file():
        out = out_dir / "bodies.dump"
        header = ["c_body_id_multisphere"] + [f"c_body_{p}[{k}]" for p, n in
                                              (("xcm", 3), ("vcm", 3), ("omega", 3), ("quat", 4))
                                              for k in range(1, n + 1)]
        header += ["c_body_masstotal"] + [f"c_body_ex_space[{k}]" for k in (1, 2, 3)]
        with open(out, "w") as f:
            for step, _names, rows, box in _read_frames(rb):
                d = {name: rows[:, j] for j, name in enumerate(_RAW_BODY_COLS)}
                _write_local(f, step, box, header, body_rows(d) if len(rows) else np.zeros((0, 18)), {0})
        written.append(out)

    ra = raw / "atoms.dump"
    atoms: dict[int, tuple[np.ndarray, list[str], list[str]]] = {}
    if ra.is_file():
        for step, names, rows, box in _read_frames(ra):
            atoms[step] = (rows, names, box)

    rc = raw / "contacts.dump"
    if rc.is_file() and atoms:
        out = out_dir / "contacts.dump"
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
        out = out_dir / "wall_contacts.dump"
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


# ---------------------------------------------------------------------------------------------------
# The engine


class LammpsEngine:
    """LAMMPS (PyPI ``lammps`` module) in a child process on a rendered input."""

    name = "lammps"

    def check(self, scene, ranks: int) -> None:
        inf = lammps_info()
        if inf.missing_packages or inf.missing_styles:
            raise EngineNotAvailable(f"engine: this LAMMPS ({inf.version}) lacks "
                                     f"{', '.join(inf.missing_packages + inf.missing_styles)}")
        if scene.grains.shape == "rod" and scene.grains.representation != "multisphere":
            raise InputError(f"grains.representation: the LAMMPS engine runs rods as 'multisphere' rigid bodies "
                             f"(got {scene.grains.representation!r}; atom_style body cannot carry the paper's "
                             "contact model, see docs/lammps.md)")
        if ranks > 1:
            child_command(Path("."), ranks)  # raises if no mpiexec

    def version(self, scene=None) -> str:
        return lammps_info().version

    def prepare(self, scene, run_dir: Path, ranks: int) -> dict:
        return render_input(scene, run_dir, ranks=ranks)

    def execute(self, run_dir: Path, ranks: int, on_line, wall_time_limit_s, hang_timeout_s):
        from ..process import run_streaming
        result = run_streaming(child_command(run_dir.resolve(), ranks), cwd=run_dir,
                               log_path=run_dir / "engine.log", on_line=on_line,
                               wall_time_limit_s=wall_time_limit_s, hang_timeout_s=hang_timeout_s,
                               env=_child_env())
        if (run_dir / RAW_DIR).is_dir():
            try:
                convert_raw_dumps(run_dir)
            except Exception as e:  # noqa: BLE001 - a failed run's partial dumps may be unreadable
                if result.returncode == 0 and result.reason == "exited":
                    from ..errors import EngineError
                    raise EngineError(f"lammps: converting the raw dumps of {run_dir} failed: {e}") from e
        return result


# ---------------------------------------------------------------------------------------------------
# Head-on collision (the LAMMPS counterpart of silowf.collision)

COLLISION_TARGETS = ("grain–grain", "grain–wall", "sphere–rim")


def render_collision(scene, directory: str | Path, target: str = "grain–grain", speed: float = 0.1,
                     dt_fraction: float = 0.002, incidence_deg: float = 0.0) -> Path:
    """Write ``collision.in`` (+ ``lammps_plan.json``, ``rod.mol``) into ``directory``.

    ``grain–grain``: two grains approach along x (rods end-on, along their axes); ``grain–wall``: a grain
    falls along −z onto the base plate's region wall (a rod end-on); ``sphere–rim``: a sphere hits the
    orifice rim head-on (45° below the plate's plane, along the rim's normal), through the rim callback.
    ``incidence_deg`` (sphere on plate or rim only) tilts the approach from the normal towards a tangent
    (plate: x; rim: along the rim, y) to exercise friction; ``collision.txt`` then also has the tangential
    velocity and the angular velocity about n × t.
    """
    from ..render import _environment
    from ..scene import resolve

    if target not in COLLISION_TARGETS:
        raise ValueError(f"target must be one of {COLLISION_TARGETS}")
    directory = Path(directory)
    res = resolve(scene)
    ctx = input_context(scene)
    g = res["grains"]
    d, L = g["diameter_m"], g["length_m"]
    if target == "sphere–rim" and ctx["multisphere"]:
        raise ValueError("the rim collision is for spheres")
    wallish = target != "grain–grain"
    t_c = res["time"]["contact_time_s"] * (math.sqrt(2.0) if wallish else 1.0)
    ctx["dt"] = dt_fraction * t_c
    ctx["target"] = target
    gap = 0.05 * d
    span = 3.0 * L + ctx["orifice_radius"]
    ctx["box"] = {"xlo": -span, "xhi": span, "ylo": -span, "yhi": span, "zlo": -span, "zhi": span}
    th = math.radians(incidence_deg)
    if incidence_deg and (target == "grain–grain" or ctx["multisphere"]):
        raise ValueError("oblique collisions are for a sphere on the plate or the rim")
    vn_, vt_ = speed * math.cos(th), speed * math.sin(th)
    shift = gap * math.tan(th)
    if target == "grain–wall":
        ctx["collision_grains"] = [dict(x=-shift, y=0.0, z=L / 2 + gap, vx=vt_, vy=0.0, vz=-vn_, angle=-90.0)]
        ctx["probe_velocity"] = "vz[1]"
        ctx["probe_tangential"] = "vx[1]"
        ctx["probe_spin"] = "c_sy"
    elif target == "sphere–rim":
        Ro, a = ctx["orifice_radius"], d / 2.0
        c = math.sqrt(0.5)
        r0 = a + gap  # centre distance from the rim point along n = (−c, 0, c)
        ctx["collision_grains"] = [dict(x=Ro - c * r0, y=-shift, z=c * r0, vx=c * vn_, vy=vt_, vz=-c * vn_,
                                        angle=0.0)]
        ctx["probe_velocity"] = f"-{c!r}*vx[1]+{c!r}*vz[1]"
        ctx["probe_tangential"] = "vy[1]"
        ctx["probe_spin"] = f"-{c!r}*c_sx-{c!r}*c_sz"
    else:
        ctx["collision_grains"] = [
            dict(x=-(L / 2 + gap / 2), y=0.0, z=0.0, vx=speed, vy=0.0, vz=0.0, angle=0.0),
            dict(x=L / 2 + gap / 2, y=0.0, z=0.0, vx=-speed, vy=0.0, vz=0.0, angle=0.0)]
        ctx["probe_velocity"] = "vx[1]"
        ctx["probe_tangential"] = "vy[1]"
        ctx["probe_spin"] = "c_sz"
    travel = gap / (speed * math.cos(th) * (2 if target == "grain–grain" else 1))
    ctx["steps"] = int(math.ceil((travel + 2.0 * t_c) / ctx["dt"]))
    directory.mkdir(parents=True, exist_ok=True)
    env = _environment()
    if ctx["multisphere"]:
        (directory / ctx["files"]["molecule"]).write_text(env.get_template("lammps/rod.mol.j2").render(**ctx))
    deck = directory / "collision.in"
    deck.write_text(env.get_template("lammps/collision.in.j2").render(**ctx))
    plan = _plan(ctx, res)
    plan["rim"]["dt"] = ctx["dt"]
    plan.update(input=deck.name, rim_on=target == "sphere–rim")
    (directory / PLAN_NAME).write_text(json.dumps(plan, indent=1) + "\n")
    return deck


def run_collision(scene, directory: str | Path, target: str = "grain–grain", speed: float = 0.1,
                  dt_fraction: float = 0.002, incidence_deg: float = 0.0) -> np.ndarray:
    """Render and run a collision input; returns the rows of ``collision.txt``:
    time, normal velocity, tangential velocity, angular velocity about n × t (of grain 1)."""
    from ..errors import EngineError

    directory = Path(directory)
    render_collision(scene, directory, target, speed, dt_fraction, incidence_deg)
    argv = [sys.executable, "-u", "-m", "silowf.engines.lammps_child", "--collision", str(directory.resolve())]
    proc = subprocess.run(argv, cwd=directory, capture_output=True, text=True, errors="replace",
                          stdin=subprocess.DEVNULL, timeout=600, env=_child_env())
    errors = [ln for ln in proc.stdout.splitlines() if ln.startswith("ERROR")]
    if proc.returncode != 0 or errors:
        raise EngineError(f"LAMMPS failed: {errors[0] if errors else proc.returncode} {proc.stderr[-500:]}",
                          errors[0] if errors else None)
    return np.loadtxt(directory / "collision.txt", comments="#", ndmin=2)


def measure_collision(scene, directory: str | Path, target: str = "grain–grain", speed: float = 0.1,
                      dt_fraction: float = 0.002):
    """Run the collision input with LAMMPS (child process) and measure e_n and the contact time.

    Targets for the contact time: t_c (m_eff = m/2) grain–grain, √2 t_c (m_eff = m) against a wall or the
    rim. Returns :class:`silowf.collision.CollisionResult`.
    """
    from ..collision import collision_result

    data = run_collision(scene, directory, target, speed, dt_fraction)
    return collision_result(scene, data[:, 0], data[:, 1], speed, wall=target != "grain–grain")
