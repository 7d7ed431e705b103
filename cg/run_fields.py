"""RUN_DIR/trajectory.h5 -> RUN_DIR/fields.h5 (+ .xdmf), fields_rz.png, orifice_region.csv.

Called by ``silowf fields RUN_DIR`` (wired in silowf/cli.py)."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from .compute import CoarseGraining, Contacts, WallContacts
from .fields import FORMAT, FORMAT_VERSION, write_xdmf
from .grids import AxisymmetricGrid, CartesianGrid
from .kernels import Kernel
from .regions import region_average_cylinder, time_average


class Trajectory:
    """Minimal reader of the silowf trajectory layout (format "silowf-trajectory", version 1)."""

    def __init__(self, path):
        import h5py

        self.path = Path(path)
        self.h5 = h5py.File(self.path, "r")
        fmt = self.h5.attrs.get("format", "")
        if isinstance(fmt, bytes):
            fmt = fmt.decode()
        if fmt != "silowf-trajectory":
            raise ValueError(f"{self.path}: not a silowf trajectory (format={fmt!r})")
        g = self.h5["grains"]
        self.mass = g["mass"][()]
        self.volume = g["volume"][()]
        self.length = g["length"][()]
        self.diameter = g["diameter"][()]
        shape = g.attrs.get("shape", "sphere")
        self.shape = shape.decode() if isinstance(shape, bytes) else str(shape)
        fr = self.h5["frames"]
        self.time = fr["time"][()]
        self.step = fr["step"][()]
        self.n_frames = len(self.time)
        self.has_axis = "axis" in fr
        self.has_contacts = "contacts" in self.h5 and "offset" in self.h5["contacts"]
        sh = self.h5.attrs.get("scene_hash", "")
        self.scene_hash = sh.decode() if isinstance(sh, bytes) else str(sh)

    def frame(self, f: int):
        fr = self.h5["frames"]
        pos = fr["position"][f].astype(float)
        vel = fr["velocity"][f].astype(float)
        if "present" in fr:
            present = fr["present"][f].astype(bool)
            pos[~present] = np.nan
        axis = fr["axis"][f].astype(float) if self.has_axis else None
        return pos, vel, axis

    def contacts(self, f: int):
        if not self.has_contacts:
            return None, None
        c = self.h5["contacts"]
        o0, o1 = (int(v) for v in c["offset"][f:f + 2])
        i = c["i"][o0:o1].astype(np.int64)
        j = c["j"][o0:o1].astype(np.int64)
        force = c["force"][o0:o1].astype(float)
        cp = c["contact_point"][o0:o1].astype(float) if "contact_point" in c else None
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
                raise ValueError("wall contacts need /contacts/contact_point")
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


def compute_run_fields(run_dir, out=None, grid="rz", width=None, kernel="gaussian", times=None,
                       snapshot_fractions=(0.8, 0.6, 0.4, 0.2), spacing=None, nthreads=0,
                       csv_every=1, plot=True) -> Path:
    """Coarse-grain a run.

    run_dir : directory with trajectory.h5 and scene.resolved.json.
    out : output HDF5 (default RUN_DIR/fields.h5); an XDMF sidecar is written next to it.
    grid : "rz" (axisymmetric, default) or "xyz" (Cartesian box around the silo).
    width : kernel width w [m]; default L/4 with L the grain length tip to tip from the trajectory
        (for spheres L = d, so w = d/4).
    kernel : "gaussian" (paper), "shifted_gaussian" or "lucy"; cutoff 4 w.
    times : None -> instantaneous snapshots at ``snapshot_fractions`` of the initial bed height;
        a list of floats -> instantaneous snapshots at the frames nearest those times [s];
        a list of (t0, t1) pairs -> time averages over the frames with t0 <= t <= t1.
    spacing : grid spacing [m] (default w/2).
    Writes also RUN_DIR/orifice_region.csv (every ``csv_every``-th frame; columns time_s,
    mass_in_silo_kg, phi, vz_m_per_s, Ozz) and RUN_DIR/fields_rz.png (figure-7 layout).
    Returns the HDF5 path.
    """
    import h5py

    run_dir = Path(run_dir)
    scene = json.loads((run_dir / "scene.resolved.json").read_text())
    silo = scene["silo"]
    R_silo = 0.5 * float(silo["diameter_m"])
    D_or = float(silo["orifice_diameter_m"])
    base_z = float(silo.get("base_z_m", 0.0))
    H_silo = float(silo.get("height_m", 1.0))
    traj = Trajectory(run_dir / "trajectory.h5")
    try:
        L = float(np.nanmax(traj.length)) if traj.length.size else float(scene["grains"]["length_m"])
        w = float(width) if width is not None else L / 4.0
        ker = Kernel(kernel, w, 4.0)
        h = float(spacing) if spacing is not None else w / 2.0
        # vertical extent: base (minus the kernel reach) to the top of the initial bed (plus the reach)
        pos0, _, _ = traj.frame(0)
        inside0 = np.isfinite(pos0[:, 2]) & (pos0[:, 2] > base_z)
        z_top = float(np.nanmax(pos0[inside0, 2])) if np.any(inside0) else base_z + H_silo
        z_lo = base_z - ker.cutoff
        z_hi = min(base_z + H_silo, z_top) + ker.cutoff
        if grid == "rz":
            g = AxisymmetricGrid.from_spacing(R_silo, z_lo, z_hi, h)
        elif grid == "xyz":
            g = CartesianGrid.from_spacing((-R_silo, -R_silo, z_lo), (R_silo, R_silo, z_hi), h)
        else:
            raise ValueError("grid must be 'rz' or 'xyz'")
        cgc = CoarseGraining(g, ker, nthreads=nthreads)
        # a small fine (r, z) grid for the orifice region of every frame
        z1 = base_z + L / 2.0
        hr = min(w / 4.0, D_or / 8.0, L / 16.0)
        reg_grid = AxisymmetricGrid(D_or / 2.0, base_z, z1,
                                    (max(1, int(np.ceil(D_or / 2 / hr))), max(1, int(np.ceil((z1 - base_z) / hr)))))
        reg_cg = CoarseGraining(reg_grid, ker, nthreads=nthreads)

        # per-frame: mass in silo, bed height, orifice region averages
        rows = []
        heights = np.zeros(traj.n_frames)
        for f in range(traj.n_frames):
            pos, vel, axis = traj.frame(f)
            inside = np.isfinite(pos[:, 2]) & (pos[:, 2] > base_z)
            heights[f] = _bed_height(pos, base_z)
            if f % max(1, int(csv_every)) == 0 or f == traj.n_frames - 1:
                # only grains that can reach the region matter
                near = np.isfinite(pos[:, 2]) & (np.abs(pos[:, 2] - 0.5 * (base_z + z1)) < ker.cutoff + L) & \
                    (np.hypot(pos[:, 0], pos[:, 1]) < D_or / 2 + ker.cutoff)
                fr = reg_cg.compute(pos[near], vel[near], traj.mass[near], traj.volume[near],
                                    None if axis is None else axis[near])
                av = region_average_cylinder(fr, D_or / 2.0, base_z, z1)
                rows.append((float(traj.time[f]), float(traj.mass[inside].sum()), av["phi"], av["vz"], av["Ozz"]))
        with open(run_dir / "orifice_region.csv", "w", newline="") as fh:
            wr = csv.writer(fh)
            wr.writerow(["time_s", "mass_in_silo_kg", "phi", "vz_m_per_s", "Ozz"])
            for r in rows:
                wr.writerow([f"{r[0]:.9g}", f"{r[1]:.9g}", f"{r[2]:.9g}", f"{r[3]:.9g}", f"{r[4]:.9g}"])

        def frame_fields(f):
            pos, vel, axis = traj.frame(f)
            contacts, walls = traj.contacts(f)
            src = {"run_hash": traj.scene_hash, "trajectory": str(traj.path.name), "frame": int(f),
                   "step": int(traj.step[f])}
            return cgc.compute(pos, vel, traj.mass, traj.volume, axis if traj.shape == "rod" or axis is not None
                               else None, contacts, walls, time=float(traj.time[f]), source=src)

        snaps = []  # (name, Fields, extra attrs, title)
        if times is None:
            H0 = heights[0]
            for frac in snapshot_fractions:
                f = int(np.argmin(np.abs(heights - frac * H0)))
                fl = frame_fields(f)
                snaps.append((f"bed_{int(round(100 * frac)):02d}pct", fl,
                              {"bed_height_fraction": float(frac), "bed_height_m": float(heights[f]),
                               "frame": f}, f"{int(round(100 * frac))} % bed, t = {traj.time[f]:.2f} s"))
        else:
            for k, t in enumerate(times):
                if np.ndim(t) == 0:
                    f = int(np.argmin(np.abs(traj.time - float(t))))
                    fl = frame_fields(f)
                    snaps.append((f"t_{k:02d}", fl, {"frame": f}, f"t = {traj.time[f]:.3f} s"))
                else:
                    t0, t1 = (float(v) for v in t)
                    sel = np.nonzero((traj.time >= t0) & (traj.time <= t1))[0]
                    if sel.size == 0:
                        raise ValueError(f"no frame in the time window [{t0}, {t1}]")
                    fl = time_average([frame_fields(int(f)) for f in sel])
                    fl.time_window = (t0, t1)
                    snaps.append((f"avg_{k:02d}", fl, {"frames": sel}, f"<{t0:.2f}-{t1:.2f} s>"))

        out = Path(out) if out is not None else run_dir / "fields.h5"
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
            ds = h5.create_dataset("orifice_region", data=np.asarray(rows, float).reshape(-1, 5))
            ds.attrs["columns"] = ["time_s", "mass_in_silo_kg", "phi", "vz_m_per_s", "Ozz"]
        write_xdmf(out, [(f"snapshots/{s[0]}", s[1]) for s in snaps])
        if plot and snaps:
            from .plot import figure7

            figure7([s[1] for s in snaps], titles=[s[3] for s in snaps], path=run_dir / "fields_rz.png")
        return out
    finally:
        traj.close()
