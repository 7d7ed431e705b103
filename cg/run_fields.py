"""RUN_DIR/trajectory.h5 -> RUN_DIR/fields.h5 (+ .xdmf), fields_rz.png, orifice_region.csv.

Called by ``silowf fields RUN_DIR`` (wired in silowf/cli.py)."""
from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from silowf.errors import DumpFormatError, InputError
from silowf.io.frame_progress import CountProgress
from silowf.io.h5read import read_errors
from silowf.io.trajectory import open_trajectory
from silowf.rundir import FIELDS_H5, FIELDS_PLOT, ORIFICE_CSV, RESOLVED_NAME, TRAJECTORY

from .compute import CoarseGraining, Contacts, WallContacts
from .fields import FORMAT, FORMAT_VERSION, write_xdmf
from .grids import AxisymmetricGrid, CartesianGrid, fields_nbytes, nodes_for_spacing
from .kernels import Kernel
from .regions import region_average_cylinder, time_average

#: columns of orifice_region.csv (and of the ``orifice_region`` dataset of fields.h5)
ORIFICE_COLUMNS = ("time_s", "mass_in_silo_kg", "phi", "vz_m_per_s", "Ozz")
#: a coarse-graining is refused when its estimated memory exceeds this fraction of the available memory
MEMORY_FRACTION = 0.5


class Trajectory:
    """Frame-by-frame reader of ``trajectory.h5`` (its layout checked by
    :func:`silowf.io.trajectory.check_trajectory`; grain masses and volumes must be finite and > 0)."""

    def __init__(self, path):
        self.path = Path(path)
        self.h5 = open_trajectory(self.path)
        try:
            self._load()
        except BaseException:
            self.h5.close()
            raise

    def _load(self):
        g = self.h5["grains"]
        with read_errors(self.path, "/grains"):
            self.mass = g["mass"][()]
            self.volume = g["volume"][()]
            self.length = g["length"][()]
            self.diameter = g["diameter"][()]
        if self.mass.size == 0:
            raise DumpFormatError(f"{self.path}: no grains (nothing to coarse-grain)")
        for name, a in (("mass", self.mass), ("volume", self.volume)):
            if not np.all(np.isfinite(a) & (a > 0)):
                raise DumpFormatError(
                    f"{self.path}: /grains/{name} must be finite and > 0 for every grain (convert the "
                    "dumps with the run's scene.resolved.json: 'silowf parse RUN_DIR'; dumps silowf did "
                    "not write need a mass column, or --density with a radius column)")
        shape = g.attrs.get("shape", "sphere")
        self.shape = shape.decode() if isinstance(shape, bytes) else str(shape)
        fr = self.h5["frames"]
        with read_errors(self.path, "/frames"):
            self.time = fr["time"][()]
            self.step = fr["step"][()]
        self.n_frames = len(self.time)
        if self.n_frames == 0:
            raise DumpFormatError(f"{self.path}: no frames (nothing to coarse-grain)")
        self.has_axis = "axis" in fr
        self.has_contacts = "contacts" in self.h5
        sh = self.h5.attrs.get("scene_hash", "")
        self.scene_hash = sh.decode() if isinstance(sh, bytes) else str(sh)

    def frame(self, f: int):
        fr = self.h5["frames"]
        with read_errors(self.path, f"frame {f}"):
            pos = fr["position"][f].astype(float)
            vel = fr["velocity"][f].astype(float)
            present = fr["present"][f].astype(bool)
            axis = fr["axis"][f].astype(float) if self.has_axis else None
        pos[~present] = np.nan
        return pos, vel, axis

    def contacts(self, f: int):
        if not self.has_contacts:
            return None, None
        c = self.h5["contacts"]
        with read_errors(self.path, f"the contacts of frame {f}"):
            o0, o1 = (int(v) for v in c["offset"][f:f + 2])
            i = c["i"][o0:o1].astype(np.int64)
            j = c["j"][o0:o1].astype(np.int64)
            force = c["force"][o0:o1].astype(float)
            cp = c["contact_point"][o0:o1].astype(float) if "contact_point" in c else None
        if cp is not None and len(cp) and np.isnan(cp).all():
            cp = None  # sphere contacts dumped without points: the straight branch r_i -> r_j
        n = len(self.mass)
        if len(i) and (i.min() < 0 or i.max() >= n or j.min() < -1 or j.max() >= n):
            raise DumpFormatError(f"{self.path}: /contacts/i or j of frame {f} is not a grain row "
                                  f"(0 to {n - 1}, j = -1 for walls)")
        wall = j < 0
        gg = ~wall
        ig, jg, fg = i[gg], j[gg], force[gg]
        cpg = cp[gg] if cp is not None else None
        # each pair once: if a pair is listed in both orders keep the row with i < j
        if len(ig):
            a = np.minimum(ig, jg)
            b = np.maximum(ig, jg)
            key = a * (int(b.max()) + 1) + b
            _, first = np.unique(key, return_index=True)
            if len(first) < len(key):
                keep = np.zeros(len(key), bool)
                keep[first] = True
                dup_pairs = np.bincount(np.unique(key, return_inverse=True)[1]) > 1
                inv = np.unique(key, return_inverse=True)[1]
                keep = np.where(dup_pairs[inv], ig < jg, keep)
                ig, jg, fg = ig[keep], jg[keep], fg[keep]
                cpg = cpg[keep] if cpg is not None else None
        contacts = Contacts(ig, jg, fg, cpg) if len(ig) else None
        walls = None
        if np.any(wall):
            if cp is None:
                raise DumpFormatError(f"{self.path}: wall contacts need /contacts/contact_point")
            walls = WallContacts(i[wall], force[wall], cp[wall])
        return contacts, walls

    def close(self):
        self.h5.close()


def _bed_height(pos, base_z):
    """Bed height of a frame: 99th percentile of the z of grains above the base plate, minus base_z."""
    z = pos[:, 2]
    z = z[np.isfinite(z) & (z > base_z)]
    if z.size == 0:
        return 0.0
    return float(np.percentile(z, 99.0) - base_z)


@dataclass(frozen=True)
class SceneGeometry:
    """What the fields need of ``scene.resolved.json`` [m]."""

    silo_radius_m: float
    orifice_diameter_m: float
    base_z_m: float
    silo_height_m: float
    grain_length_m: float | None
    d_star_m: float | None = None  # the grain's equivalent diameter, for figure axes in d*


def read_scene_geometry(path: str | os.PathLike) -> SceneGeometry:
    """The silo (``silo.diameter_m``, ``orifice_diameter_m``, optional ``base_z_m``, ``height_m``) and
    the grain length (``grains.length_m``, optional) of ``scene.resolved.json``, checked; raises
    :class:`InputError` naming the file and the key."""
    path = Path(path)
    try:
        scene = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: no such file (the resolved scene written by 'silowf run')") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read the resolved scene: {exc.strerror}") from exc
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file (expected the JSON resolved scene)") from None
    except ValueError as exc:
        raise InputError(f"{path}: not valid JSON ({exc})") from exc

    def section(name: str, required: bool) -> dict:
        sec = scene.get(name) if isinstance(scene, dict) else None
        if sec is None and not required and isinstance(scene, dict):
            return {}
        if not isinstance(sec, dict):
            raise InputError(f"{path}: '{name}' must be an object (the resolved scene written by "
                             f"'silowf run'), found {json.dumps(sec)[:40]}")
        return sec

    def length(sec: dict, where: str, key: str, default: float | None = None, *, required: bool = False,
               positive: bool = True) -> float | None:
        v = sec.get(key)
        if v is None:
            if required:
                raise InputError(f"{path}: {where}.{key} is missing (expected a length in m)")
            return default
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or (positive and v <= 0):
            raise InputError(f"{path}: {where}.{key} = {json.dumps(v)[:40]}, expected a finite "
                             f"length{' > 0' if positive else ''} in m")
        return float(v)

    silo, grains = section("silo", True), section("grains", False)
    diameter = length(silo, "silo", "diameter_m", required=True)
    orifice = length(silo, "silo", "orifice_diameter_m", required=True)
    if orifice > diameter:
        raise InputError(f"{path}: silo.orifice_diameter_m = {orifice:g} exceeds silo.diameter_m = "
                         f"{diameter:g}")
    return SceneGeometry(0.5 * diameter, orifice, length(silo, "silo", "base_z_m", 0.0, positive=False),
                         length(silo, "silo", "height_m", 1.0), length(grains, "grains", "length_m"),
                         length(grains, "grains", "d_star_m"))


def available_memory_bytes() -> float:
    """Memory [B] that can still be allocated: ``MemAvailable`` (Linux), capped by a cgroup v2 limit;
    the free physical pages elsewhere."""
    avail = math.inf
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    avail = 1024.0 * float(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if limit != "max":
            used = float(Path("/sys/fs/cgroup/memory.current").read_text())
            avail = min(avail, float(limit) - used)
    except (OSError, ValueError):
        pass
    if math.isinf(avail):
        avail = float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    return avail


def _gib(nbytes: float) -> str:
    return f"{nbytes / 2**30:.3g} GiB" if nbytes < 2**40 else f"{nbytes / 2**40:.3g} TiB"


@dataclass
class _Snapshot:
    """A planned snapshot: its start time [s], name prefix (``t``, ``avg``, ``bed_NNpct``), frames,
    HDF5 attrs, figure title and, for a time average, the requested window (t0, t1) [s]."""

    time: float
    kind: str
    frames: list[int]
    extra: dict
    title: str
    window: tuple[float, float] | None = None


def _time_plan(traj: Trajectory, times) -> list[_Snapshot]:
    """The snapshot of each requested time [s] or (t0, t1) window, checked against the frame times;
    refuses (InputError, naming --times) what no frame matches."""
    t = traj.time
    if not np.all(np.isfinite(t)):
        raise InputError(f"--times: {traj.path} has no frame times (frames/time is NaN: convert the "
                         "dumps with the run's scene.resolved.json or give --dt, or use the default "
                         "snapshots)")
    tol = 0.5 * float(np.median(np.diff(t))) if t.size > 1 else 0.0
    span = f"the frames span {t[0]:.6g} to {t[-1]:.6g} s"
    plan = []
    for item in times:
        vals = np.atleast_1d(np.asarray(item, dtype=float))
        if vals.shape not in ((1,), (2,)) or not np.all(np.isfinite(vals)):
            raise InputError(f"--times {item!r}: expected a finite time or a (t0, t1) window in s")
        if vals.size == 1:
            tt = float(vals[0])
            if not t[0] - tol <= tt <= t[-1] + tol:
                raise InputError(f"--times {tt:g}: no frame near t = {tt:g} s ({span})")
            f = int(np.argmin(np.abs(t - tt)))
            plan.append(_Snapshot(float(t[f]), "t", [f], {"frame": f}, f"t = {t[f]:.3f} s"))
        else:
            t0, t1 = (float(v) for v in vals)
            sel = np.nonzero((t >= t0) & (t <= t1))[0]
            if sel.size == 0:
                raise InputError(f"--times window [{t0:g}, {t1:g}] s holds no frame ({span})")
            plan.append(_Snapshot(t0, "avg", [int(f) for f in sel], {"frames": sel},
                                  f"<{t0:.2f}-{t1:.2f} s>", (t0, t1)))
    return plan


def _bed_plan(traj: Trajectory, heights: np.ndarray, fractions) -> list[_Snapshot]:
    """Snapshots where the bed height first falls to each fraction of the initial one; a fraction that
    is never reached gives the lowest bed, titled "<f> % not reached: <g> % bed"."""
    H0 = heights[0]
    plan = []
    for frac in fractions:
        target = frac * H0
        below = np.flatnonzero(heights <= target)
        if below.size:
            f = int(below[0])
            if f > 0 and abs(heights[f - 1] - target) < abs(heights[f] - target):
                f -= 1
        else:
            f = int(np.argmin(heights))
        got = heights[f] / H0 if H0 > 0 else 0.0
        pct = f"{int(round(100 * frac))} %"
        label = f"{pct} bed" if below.size else f"{pct} not reached: {int(round(100 * got))} % bed"
        plan.append(_Snapshot(
            float(traj.time[f]), f"bed_{int(round(100 * frac)):02d}pct", [f],
            {"bed_height_fraction": float(frac), "bed_height_fraction_reached": bool(below.size),
             "bed_height_m": float(heights[f]), "bed_height_fraction_shown": float(got), "frame": f},
            f"{label}, t = {traj.time[f]:.2f} s"))
    return plan


def compute_run_fields(run_dir, out=None, grid="rz", width=None, kernel="gaussian", times=None,
                       snapshot_fractions=(0.8, 0.6, 0.4, 0.2), spacing=None, nthreads=0,
                       csv_every=1, plot=True) -> Path:
    """Coarse-grain a run.

    run_dir : directory with trajectory.h5 and scene.resolved.json (both checked: InputError /
        DumpFormatError, exit status 2, before anything is written).
    out : output HDF5 (default RUN_DIR/fields.h5); an XDMF sidecar is written next to it.
    grid : "rz" (axisymmetric, default) or "xyz" (Cartesian box around the silo).
    width : kernel width w [m]; default L/4 with L the grain length tip to tip from the trajectory
        (for spheres L = d, so w = d/4).
    kernel : "gaussian" (paper), "shifted_gaussian" or "lucy"; cutoff 4 w.
    times : None -> instantaneous snapshots where the bed first falls to ``snapshot_fractions`` of the
        initial bed height (a fraction never reached: the lowest bed, flagged in its title and by
        ``bed_height_fraction_reached = False``); a list of floats -> instantaneous snapshots at the
        frames nearest those times [s]; a list of (t0, t1) pairs -> time averages over the frames with
        t0 <= t <= t1.  Snapshots are stored (and drawn) in time order.
    spacing : grid spacing [m] (default w/2).  A grid whose fields would need more than
        ``MEMORY_FRACTION`` of the available memory is refused (InputError) before any allocation.
    Writes also RUN_DIR/orifice_region.csv (every ``csv_every``-th frame; columns ``ORIFICE_COLUMNS``)
    and RUN_DIR/fields_rz.png (figure-7 layout).  Returns the HDF5 path.
    """
    import h5py

    run_dir = Path(run_dir)
    geo = read_scene_geometry(run_dir / RESOLVED_NAME)
    R_silo, D_or, base_z, H_silo = geo.silo_radius_m, geo.orifice_diameter_m, geo.base_z_m, geo.silo_height_m
    if grid not in ("rz", "xyz"):
        raise InputError(f"--grid {grid!r}: expected 'rz' or 'xyz'")
    traj = Trajectory(run_dir / TRAJECTORY)
    try:
        L = float(np.nanmax(traj.length)) if np.any(np.isfinite(traj.length)) else geo.grain_length_m
        if L is None or not L > 0:
            raise DumpFormatError(f"{traj.path}: /grains/length has no finite length > 0 and the resolved "
                                  "scene gives no grains.length_m")
        w = float(width) if width is not None else L / 4.0
        h = float(spacing) if spacing is not None else w / 2.0
        for option, v in (("--width", w), ("--spacing", h)):
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{option} {v!r}: expected a finite length > 0 in m")
        ker = Kernel(kernel, w, 4.0)
        # vertical extent: base (minus the kernel reach) to the top of the initial bed (plus the reach)
        pos0, _, _ = traj.frame(0)
        inside0 = np.isfinite(pos0[:, 2]) & (pos0[:, 2] > base_z)
        z_top = float(np.nanmax(pos0[inside0, 2])) if np.any(inside0) else base_z + H_silo
        z_lo = base_z - ker.cutoff
        z_hi = min(base_z + H_silo, z_top) + ker.cutoff
        # a small fine (r, z) grid for the orifice region of every frame
        z1 = base_z + L / 2.0
        hr = min(w / 4.0, D_or / 8.0, L / 16.0)
        plan = _time_plan(traj, times) if times is not None else None
        n_fields = len(snapshot_fractions) if plan is None else len(plan) + max(len(p.frames) for p in plan)
        extents = (R_silo, z_hi - z_lo) if grid == "rz" else (2 * R_silo, 2 * R_silo, z_hi - z_lo)
        nodes = nodes_for_spacing(extents, h)
        need = fields_nbytes(nodes, n_fields) + fields_nbytes(nodes_for_spacing((D_or / 2, z1 - base_z), hr), 1)
        avail = available_memory_bytes()
        if not need <= MEMORY_FRACTION * avail:
            raise InputError(
                f"--width {w:.3g} m, spacing {h:.3g} m: the {grid} grid ({nodes:.3g} nodes, {n_fields} "
                f"fields) needs about {_gib(need)}, more than {MEMORY_FRACTION:.0%} of the "
                f"{_gib(avail)} of memory available; use a larger --width or --spacing")
        if grid == "rz":
            g = AxisymmetricGrid.from_spacing(R_silo, z_lo, z_hi, h)
        else:
            g = CartesianGrid.from_spacing((-R_silo, -R_silo, z_lo), (R_silo, R_silo, z_hi), h)
        cgc = CoarseGraining(g, ker, nthreads=nthreads)
        reg_grid = AxisymmetricGrid(D_or / 2.0, base_z, z1,
                                    (max(1, int(np.ceil(D_or / 2 / hr))), max(1, int(np.ceil((z1 - base_z) / hr)))))
        reg_cg = CoarseGraining(reg_grid, ker, nthreads=nthreads)

        # per-frame: mass in silo, bed height, orifice region averages
        rows = []
        heights = np.zeros(traj.n_frames)
        progress = CountProgress("fields", "frame", traj.n_frames)
        for f in range(traj.n_frames):
            progress.step()
            pos, vel, axis = traj.frame(f)
            inside = np.isfinite(pos[:, 2]) & (pos[:, 2] > base_z)
            heights[f] = _bed_height(pos, base_z)
            if f % max(1, int(csv_every)) == 0 or f == traj.n_frames - 1:
                # only grains that can reach the region matter
                near = np.isfinite(pos[:, 2]) & (np.abs(pos[:, 2] - 0.5 * (base_z + z1)) < ker.cutoff + L) & \
                    (np.hypot(pos[:, 0], pos[:, 1]) < D_or / 2 + ker.cutoff)
                if near.any():
                    fr = reg_cg.compute(pos[near], vel[near], traj.mass[near], traj.volume[near],
                                        None if axis is None else axis[near])
                    av = region_average_cylinder(fr, D_or / 2.0, base_z, z1)
                else:  # no grain within reach of the orifice region (an emptied silo)
                    av = {"phi": 0.0, "vz": math.nan, "Ozz": math.nan}
                rows.append((float(traj.time[f]), float(traj.mass[inside].sum()), av["phi"], av["vz"], av["Ozz"]))

        def frame_fields(f):
            pos, vel, axis = traj.frame(f)
            contacts, walls = traj.contacts(f)
            src = {"run_hash": traj.scene_hash, "trajectory": str(traj.path.name), "frame": int(f),
                   "step": int(traj.step[f])}
            return cgc.compute(pos, vel, traj.mass, traj.volume, axis if traj.shape == "rod" or axis is not None
                               else None, contacts, walls, time=float(traj.time[f]), source=src)

        if plan is None:
            plan = _bed_plan(traj, heights, snapshot_fractions)
        plan.sort(key=lambda p: p.time)  # stable: equal times keep the requested order
        snaps = []  # (name, Fields, extra attrs, title)
        for k, sn in enumerate(plan):
            if sn.window is not None:
                fl = time_average([frame_fields(f) for f in sn.frames])
                fl.time_window = sn.window
            else:
                fl = frame_fields(sn.frames[0])
            name = sn.kind if sn.kind.startswith("bed_") else f"{sn.kind}_{k:02d}"
            snaps.append((name, fl, sn.extra, sn.title))

        with open(run_dir / ORIFICE_CSV, "w", newline="") as fh:
            wr = csv.writer(fh)
            wr.writerow(ORIFICE_COLUMNS)
            for r in rows:
                wr.writerow([f"{v:.9g}" for v in r])
        out = Path(out) if out is not None else run_dir / FIELDS_H5
        with h5py.File(out, "w") as h5:
            h5.attrs["format"] = FORMAT
            h5.attrs["format_version"] = FORMAT_VERSION
            h5.attrs["source_run_hash"] = traj.scene_hash
            h5.attrs["source_trajectory"] = str(traj.path)
            h5.attrs["grain_length_m"] = L
            h5.attrs["grain_shape"] = traj.shape
            h5.attrs["width_rule"] = "L/4 (L = tip-to-tip length; spheres: L = d)" if width is None else "user"
            for k2, v in ker.attrs().items():
                h5.attrs[k2] = v
            h5.attrs["orifice_region"] = (f"cylinder r < {D_or / 2:.6g} m, {base_z:.6g} < z < {z1:.6g} m; "
                                          "phi volume-averaged, vz and Ozz mass-weighted")
            h5.attrs["snapshots"] = [s[0] for s in snaps]
            for name, fl, extra, _ in snaps:
                grp = fl.to_hdf5(h5, name=f"snapshots/{name}")
                for k2, v in extra.items():
                    grp.attrs[k2] = v
            ds = h5.create_dataset("orifice_region", data=np.asarray(rows, float).reshape(-1, len(ORIFICE_COLUMNS)))
            ds.attrs["columns"] = list(ORIFICE_COLUMNS)
        write_xdmf(out, [(f"snapshots/{s[0]}", s[1]) for s in snaps])
        if plot and snaps:
            from .plot import figure7

            figure7([s[1] for s in snaps], titles=[s[3] for s in snaps], path=run_dir / FIELDS_PLOT,
                    d_star_m=geo.d_star_m, suptitle=f"{run_dir.resolve().name}: coarse-grained fields, w = {w:.3g} m")
        return out
    finally:
        traj.close()
