"""Engine dumps -> ``trajectory.h5`` (layout: ``docs/formats.md``).

Conversion streams the dumps frame by frame (memory bounded by a few frames), writes to
``<out>.tmp`` and renames it over ``<out>`` only when everything succeeded, so an existing
``trajectory.h5`` is never damaged by a failed conversion.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path
from typing import Mapping, Sequence

import h5py
import numpy as np

from silowf import __version__
from silowf.errors import DumpFormatError
from silowf.io.columns import (AXIS, OMEGA, POS, QUAT, ROLES, SQ_QUAT, TS_UNITS, UNITS, VEL, classify, contact_names,
                               contact_points, first_header, first_of_pairs, get, index_of, load_json, pick, require,
                               superquadric_orientation, superquadric_sizes)
from silowf.io.dump_frame import DumpFrame
from silowf.io.dumps import DumpReader, TruncatedFrameWarning, read_timeseries
from silowf.io.foreign import ContactDump, DumpOptions
from silowf.io.grain_set import CONSTANT_COLUMNS, GrainsAppear, StaticAtoms, check_constants, first_rows, known_rows
from silowf.io.h5append import GZIP_LEVEL, Appender
from silowf.io.h5read import FORMAT, FORMAT_VERSION
from silowf.io.sources import FrameSource
from silowf.rundir import COLUMNS_NAME, DUMP_DIR, DUMP_FILES, RESOLVED_NAME, TRAJECTORY

__all__ = ["convert_dumps", "convert_run"]


# ====================================================================== conversion
def convert_run(run_dir: str | os.PathLike, **kwargs) -> Path:
    """Convert ``RUN_DIR/dumps/*`` (+ ``scene.resolved.json``, ``dumps/columns.json``,
    ``dumps/timeseries.txt``) into ``RUN_DIR/trajectory.h5`` (atomically); returns its path."""
    run_dir = Path(run_dir)
    ddir = run_dir / DUMP_DIR
    if not ddir.is_dir():
        raise DumpFormatError(f"{run_dir}: no dumps/ directory (nothing to convert)")
    paths = sorted(p for p in ddir.glob("*.dump") if p.is_file())
    if not paths:
        raise DumpFormatError(f"{ddir}: no *.dump files")
    cols = ddir / COLUMNS_NAME
    resolved = run_dir / RESOLVED_NAME
    ts = ddir / DUMP_FILES["timeseries"]
    return convert_dumps(
        paths, run_dir / TRAJECTORY,
        columns=cols if cols.is_file() else None,
        resolved=resolved if resolved.is_file() else None,
        timeseries=ts if ts.is_file() else None,
        **kwargs,
    )


def convert_dumps(
    dump_paths: Sequence[str | os.PathLike],
    out_h5: str | os.PathLike,
    columns: Mapping | str | os.PathLike | None = None,
    resolved: Mapping | str | os.PathLike | None = None,
    *,
    timeseries: str | os.PathLike | None = None,
    contacts: bool = True,
    compression: str | None = "gzip",
    contact_paths: Sequence[str | os.PathLike] = (),
    options: DumpOptions | None = None,
    on_frame=None,
) -> Path:
    """Convert dump files into one HDF5 trajectory ``out_h5`` (see ``docs/formats.md``).

    Roles are recognised from the file names (``grains``/``bodies``/``contacts``/
    ``wall_contacts``) or the content: ``dump custom`` = per-sphere atoms; ``dump local`` =
    bodies, pair contacts or wall contacts.  ``columns`` is ``columns.json`` (path or dict) naming
    the local dumps' ``c_ID[k]`` columns; ``resolved`` is ``scene.resolved.json`` (grain sizes,
    mass, dt, scene hash).  Frames missing from one of the files at the end (a truncated last
    frame) are dropped from all and recorded in the ``dropped_truncated_frames`` attrs.
    Several files of one role are pieces or per-rank files of one run (:mod:`silowf.io.sources`).
    ``contact_paths`` are contact local dumps whatever their names (a path: pair contacts; a
    :class:`~silowf.io.foreign.ContactDump`: its role), their columns named by ``options``
    (:class:`silowf.io.foreign.DumpOptions`: also ``--dt``, ``--density``, units);
    ``on_frame(frame)`` is called for each grain frame read (progress).  The grains are the union of the ids
    over all frames (grains inserted after the first frame: :mod:`silowf.io.grain_set`).
    """
    out_h5 = Path(out_h5)
    tmp = out_h5.with_name(out_h5.name + ".tmp")
    paths = [Path(p) for p in dump_paths]
    for p in paths:
        if not p.is_file():
            raise DumpFormatError(f"{p}: no such dump file")
    columns_d = load_json(columns, "column list")
    resolved_d = load_json(resolved, "resolved scene")
    opts = options or DumpOptions()
    roles: dict[str, tuple[list[Path], list[str] | None]] = {}
    tagged = [(p, classify(p, columns_d)) for p in paths]
    for c in map(ContactDump.of, contact_paths):
        if not c.path.is_file():
            raise DumpFormatError(f"{c.path}: no such contact dump file")
        tagged.append((c.path, (c.role, contact_names(c, opts, columns_d))))
    for p, (role, names) in tagged:
        if role not in ROLES:
            raise DumpFormatError(f"{p}: unknown dump role {role!r}")
        if role in roles and (roles[role][1] != names or first_header(p) != first_header(roles[role][0][0])):
            raise DumpFormatError(f"{p}: a second {role} dump with other columns than {roles[role][0][0]}")
        roles.setdefault(role, ([], names))[0].append(p)
    if "atoms" not in roles and "bodies" not in roles:
        raise DumpFormatError("no grain dump among " + ", ".join(map(str, paths)))
    ts = read_timeseries(timeseries) if timeseries is not None else None
    out_h5.parent.mkdir(parents=True, exist_ok=True)
    try:
        for union in (False, True):  # grains that appear after the first frame: again, with the union of ids
            try:
                with h5py.File(tmp, "w", rdcc_nbytes=64 << 20) as h5:
                    _Converter(h5, roles, resolved_d, ts, contacts, compression, opts, on_frame, union).run()
                break
            except GrainsAppear:
                continue
        os.replace(tmp, out_h5)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise
    return out_h5


class _Converter:
    def __init__(self, h5, roles, resolved, ts, contacts, compression, opts, on_frame, union=False):
        self.h5 = h5
        self.union = union  # grain set: the union of the ids over all frames (grain_set.first_rows)
        self.opts = opts
        self.on_frame = on_frame
        self.roles = roles
        self.resolved = resolved
        self.ts = ts
        self.want_contacts = contacts and ("contacts" in roles or "wall_contacts" in roles)
        self.compression = compression
        self.dropped: list[dict] = []
        self.readers: dict[str, FrameSource] = {}

    # ---------------------------------------------------------------- setup
    def _open(self, role: str, primary: bool = False) -> FrameSource:
        paths, names = self.roles[role]
        rd = FrameSource(paths, names, convert_units=self.opts.convert_units,
                         on_frame=self.on_frame if primary else None)
        rd.kind_atoms = first_header(paths[0])[0] == "atoms"
        self.readers[role] = rd
        return rd

    def run(self) -> None:
        try:
            self._run()
        finally:
            for rd in self.readers.values():
                rd.close()

    def _run(self) -> None:
        h5 = self.h5
        rods = "bodies" in self.roles
        prim_role = "bodies" if rods else "atoms"
        prim = self._open(prim_role, primary=True)
        prim_it = prim.frames()
        try:
            f0 = next(prim_it)
        except StopIteration:
            raise DumpFormatError(f"{prim.path}: no complete frame") from None
        if rods:
            require(f0, ("id", "x", "y", "z"), "bodies")
        else:
            require(f0, ("id",), "atom")
            if pick(f0, POS) is None:
                require(f0, ("x", "y", "z"), "atom")
        if not f0.n and not self.union:
            raise GrainsAppear
        first = first_rows(prim.paths, prim.names, self.opts.convert_units) if self.union else None
        if self.union and first is None:
            raise DumpFormatError(f"{prim.path}: no frame has a grain (every frame has 0 rows): nothing to convert")
        s0 = first.frame if first is not None else f0  # each grain's row of its first frame
        self.first_frame = first.first_frame if first is not None else np.full(f0.n, f0.index)
        ids = np.asarray(s0["id"], dtype=np.int64)
        order = np.argsort(ids, kind="stable")
        gid = ids[order]
        if gid.size > 1 and np.any(gid[1:] == gid[:-1]):
            r = int(order[np.flatnonzero(gid[1:] == gid[:-1])[0] + 1])
            raise s0.error(f"duplicate grain id {int(ids[r])}", row=r)
        self.first_frame = self.first_frame[order]
        self.constants = {k: np.asarray(s0[k], np.float64)[order] for k in CONSTANT_COLUMNS if k in s0}
        self.gid = gid
        N = gid.size
        self.N = N

        # sphere -> grain map (rods) from the first atom frame
        self.atom_ids = None
        self.dropped_detached = 0
        self.dropped_duplicates = 0
        self.dropped_detached_atoms = 0
        self.atom_body = None
        atoms_f0 = None
        if "atoms" in self.roles and rods:
            with DumpReader(self.roles["atoms"][0][0], self.roles["atoms"][1]) as ard:
                it = ard.frames()
                try:
                    atoms_f0 = next(it)
                except StopIteration:
                    raise DumpFormatError(f"{ard.path}: no complete frame") from None
                if self.union:  # the spheres of bodies that appear later: each sphere's first row
                    fa = first_rows(self.roles["atoms"][0], self.roles["atoms"][1], self.opts.convert_units)
                    atoms_f0 = fa.frame if fa is not None else atoms_f0
                require(atoms_f0, ("id", "mol"), "atom")
                aid = np.asarray(atoms_f0["id"], dtype=np.int64)
                ao = np.argsort(aid, kind="stable")
                self.atom_ids = aid[ao]
                mol = np.asarray(atoms_f0["mol"])[ao]
                body = np.full(aid.size, -1, np.int64)  # -1: the sphere's body is being removed
                body[mol != -1] = index_of(gid, mol[mol != -1], atoms_f0, "mol", "body id")
                self.atom_body = body
                if atoms_f0.step != f0.step and not self.union:
                    warnings.warn(
                        f"{ard.path}: first frame is timestep {atoms_f0.step}, the bodies dump "
                        f"starts at {f0.step}; the sphere map uses the atom dump's first frame"
                    )
                atoms_f0 = StaticAtoms(atoms_f0, ao)
                it.close()
        elif not rods or self.readers["bodies"].kind_atoms:
            self.atom_ids = gid  # spheres, or one atom per rod (superquadrics): atom id = grain id

        self._write_static(s0, atoms_f0, rods)

        # frame datasets
        fr = h5.create_group("frames")
        fr.attrs["first_step"] = int(f0.step)
        bytes_per_frame = max(1, N) * 3 * 8
        cf = int(max(1, min(256, (1 << 20) // bytes_per_frame)))
        comp = self.compression
        # per-grain float frame arrays: gzip level 1 (fast to decode where data are mostly
        # absent grains) with the NaN policy; the rest: shuffle + gzip level 4 (see Appender)
        fcomp = "gzip" if comp is not None else None
        self.apps = {
            "step": Appender(fr, "step", (), np.int64, 1024, comp, UNITS["step"]),
            "time": Appender(fr, "time", (), np.float64, 1024, comp, UNITS["time"]),
            "position": Appender(fr, "position", (N, 3), np.float64, cf, fcomp, "m", np.nan,
                                  nan_policy=True),
            "velocity": Appender(fr, "velocity", (N, 3), np.float64, cf, fcomp, "m/s", np.nan,
                                  nan_policy=True),
            "angular_velocity": Appender(fr, "angular_velocity", (N, 3), np.float64, cf, fcomp,
                                          "rad/s", np.nan, nan_policy=True),
            "present": Appender(fr, "present", (N,), bool, cf * 8, comp, "1"),
        }
        if f0.box is not None:
            self.apps["box"] = Appender(fr, "box", f0.box.shape, np.float64, 1024, comp, "m")
        if rods:
            self.apps["axis"] = Appender(fr, "axis", (N, 3), np.float64, cf, fcomp, "1", np.nan,
                                          nan_policy=True)
            self.apps["quaternion"] = Appender(fr, "quaternion", (N, 4), np.float64, cf, fcomp,
                                                "1", np.nan, nan_policy=True)
        self.dt = get(self.resolved, "deck", "dt_s", default=None)
        if self.dt is None:
            self.dt = get(self.resolved, "time", "dt_s", default=None)
        if self.dt is None:
            self.dt = self.opts.dt_s

        secondaries = []
        if self.want_contacts:
            cg = h5.create_group("contacts")
            ccf = 1 << 15
            self.capps = {
                "i": Appender(cg, "i", (), np.int64, ccf, comp, "1"),
                "j": Appender(cg, "j", (), np.int64, ccf, comp, "1"),
                "force": Appender(cg, "force", (3,), np.float64, ccf, comp, "N"),
                "contact_point": Appender(cg, "contact_point", (3,), np.float64, ccf, comp, "m"),
                "wall": Appender(cg, "wall", (), bool, ccf, comp, "1"),
                "atom_i": Appender(cg, "atom_i", (), np.int64, ccf, comp, "1"),
                "atom_j": Appender(cg, "atom_j", (), np.int64, ccf, comp, "1"),
                "wall_mesh": Appender(cg, "wall_mesh", (), np.int64, ccf, comp, "1"),
            }
            self.offsets = [0]
            for role in ("contacts", "wall_contacts"):
                if role in self.roles:
                    if role == "wall_contacts" and rods and self.atom_ids is None:
                        raise DumpFormatError(
                            f"{self.roles[role][0][0]}: wall contacts of rods need the atom dump "
                            "(grains.dump) to map sphere ids to bodies"
                        )
                    secondaries.append((role, self._open(role).frames()))

        # ------------------------------------------------------------ frame loop
        nwritten = 0
        last_step = f0.step
        stop_reason = None
        frame = f0
        while frame is not None:
            sec_frames = {}
            for role, it in secondaries:
                try:
                    sf = next(it)
                except StopIteration:
                    stop_reason = (role, frame)
                    break
                if sf.step != frame.step:
                    raise sf.error(
                        f"timestep {sf.step} does not match frame {frame.index} of "
                        f"{frame.path} (timestep {frame.step}); the dumps must share their frames"
                    )
                sec_frames[role] = sf
            if stop_reason is not None:
                break
            if nwritten and frame.step <= last_step:
                raise frame.error(
                    f"timestep {'repeats' if frame.step == last_step else 'goes back from'} "
                    f"{last_step} (timesteps must increase: a restarted run appended to the same dump? "
                    "keep one run's frames per file)")
            last_step = frame.step
            self._write_frame(frame, rods)
            if self.want_contacts:
                self._write_contacts(sec_frames, rods)
            nwritten += 1
            frame = next(prim_it, None)

        extra_dropped = 0
        if stop_reason is not None:
            role, fr_ = stop_reason
            rest = [fr_] + list(prim_it)
            extra_dropped = len(rest)
            for r_ in rest:
                self.dropped.append({"file": str(prim.path), "frame": r_.index, "step": r_.step,
                                     "reason": f"no matching frame in {self.roles[role][0][0]}"})
            warnings.warn(
                f"{self.roles[role][0][0]} ends before {prim.path}: dropping its last "
                f"{extra_dropped} frame(s) so all datasets share the same frames",
                TruncatedFrameWarning,
            )
        # any secondary frames beyond the primary's end
        for role, it in secondaries:
            for sf in it:
                self.dropped.append({"file": str(self.roles[role][0][0]), "frame": sf.index,
                                     "step": sf.step,
                                     "reason": f"no matching frame in {prim.path}"})
        for rd in self.readers.values():
            self.dropped.extend(rd.dropped)
        for a in self.apps.values():
            a.flush()
        if self.want_contacts:
            for a in self.capps.values():
                a.flush()
            off = np.asarray(self.offsets, dtype=np.int64)
            okw = ({"compression": "gzip", "compression_opts": GZIP_LEVEL, "shuffle": True}
                   if comp is not None else {})
            ds = h5["contacts"].create_dataset("offset", data=off, chunks=(max(1, min(len(off), 4096)),),
                                               **okw)
            ds.attrs["unit"] = "1"
            h5["contacts"].attrs["convention"] = (
                "force ON grain i FROM grain j (j = -1: a wall); rows of frame f are "
                "offset[f]:offset[f+1]"
            )
        if self.ts is not None:
            tg = h5.create_group("timeseries")
            for k, v in self.ts.items():
                ds = tg.create_dataset(k, data=v)
                ds.attrs["unit"] = TS_UNITS.get(k, "")
        self._write_attrs(nwritten)

    # ---------------------------------------------------------------- static data
    def _write_static(self, f0: DumpFrame, atoms_f0, rods: bool) -> None:
        h5, N, res = self.h5, self.N, self.resolved
        g = h5.create_group("grains")
        shape = get(res, "grains", "shape", default=None) or ("rod" if rods else "sphere")
        g.attrs["shape"] = str(shape)
        g.attrs["representation"] = (get(res, "grains", "representation", default=None)
                                     or ("sphere" if not rods else "superquadric"
                                         if self.readers["bodies"].kind_atoms else "multisphere"))
        order = np.argsort(np.asarray(f0["id"], dtype=np.int64), kind="stable")

        def per_grain(key: str, fallback):
            v = get(res, "grains", key, default=None)
            if v is not None:
                arr = np.asarray(v, dtype=np.float64)
                if arr.ndim == 0:
                    return np.full(N, float(arr)), RESOLVED_NAME
                if arr.shape == (N,):
                    return arr, RESOLVED_NAME
            fb = fallback()
            return (fb, "dump") if fb is not None else (np.full(N, np.nan), "unknown")

        def dump_mass():
            if "mass" in f0.data:
                return np.asarray(f0["mass"], dtype=np.float64)[order]
            rho = self.opts.density_kg_m3
            if rho is not None and not rods and "radius" in f0.data:
                return rho * (np.pi / 6.0) * (2.0 * np.asarray(f0["radius"], dtype=np.float64)[order]) ** 3
            return rho * sq[2][order] if rho is not None and sq is not None else None

        sq = superquadric_sizes(f0) if rods else None

        def dump_diam():
            if sq is not None:
                return sq[0][order]
            if not rods and "radius" in f0.data:
                return 2.0 * np.asarray(f0["radius"], dtype=np.float64)[order]
            if rods and atoms_f0 is not None and atoms_f0.radius is not None:
                d = np.full(N, np.nan)
                attached = self.atom_body >= 0
                d[self.atom_body[attached]] = 2.0 * atoms_f0.radius[attached]
                return d
            return None

        mass, src_m = per_grain("mass_kg", dump_mass)
        diam, src_d = per_grain("diameter_m", dump_diam)
        rho = self.opts.density_kg_m3
        length, src_l = per_grain("length_m", lambda: diam.copy() if not rods else (
            sq[1][order] if sq is not None else
            atoms_f0.body_lengths(self.atom_body, N) if atoms_f0 is not None else None))
        vol, src_v = per_grain(
            "volume_m3", lambda: (np.pi / 6.0) * diam**3 if not rods else sq[2][order] if sq is not None else (
                mass / rho if rho is not None else None))
        for name, data in (("id", self.gid), ("mass", mass), ("volume", vol), ("length", length),
                           ("diameter", diam)):
            ds = g.create_dataset(name, data=data)
            ds.attrs["unit"] = UNITS[name]
        g.attrs["sources"] = json.dumps({"mass": src_m, "diameter": src_d, "length": src_l,
                                         "volume": src_v})
        if rods and self.atom_ids is not None and self.atom_body is not None:
            s = h5.create_group("spheres")
            ds = s.create_dataset("atom_id", data=self.atom_ids)
            ds.attrs["unit"] = "1"
            ds = s.create_dataset("body", data=self.atom_body.astype(np.int64))
            ds.attrs["unit"] = "1"
            s.attrs["description"] = "sphere atom ids (sorted) and the /grains row of their body"

    # ---------------------------------------------------------------- per frame
    def _write_frame(self, frame: DumpFrame, rods: bool) -> None:
        N = self.N
        apps = self.apps
        if rods:
            require(frame, ("id", "x", "y", "z"), "bodies")
        if frame.n:
            idx, known = known_rows(self.gid, frame["id"])
            if not known.all():
                if not self.union:
                    raise GrainsAppear
                index_of(self.gid, frame["id"], frame, "id", "body" if rods else "grain")  # raises
            if rods and np.unique(idx).size != idx.size:
                seen = np.zeros(N, bool)
                for r, k in enumerate(idx):
                    if seen[k]:
                        raise frame.error(f"duplicate body id {int(frame['id'][r])}", row=r)
                    seen[k] = True
        else:
            idx = np.zeros(0, np.int64)
        # atoms of a multisphere body being removed (mol = -1) are not present in this frame
        keep = np.asarray(frame["mol"]) != -1 if not rods and "mol" in frame else np.ones(frame.n, bool)
        self.dropped_detached_atoms += int(frame.n - keep.sum())
        idx = idx[keep]
        check_constants(frame, np.flatnonzero(keep), idx, self.constants, self.first_frame)

        def scatter(options, width):
            out = np.full((N, width), np.nan)
            names = pick(frame, options)
            if names is not None and frame.n:
                for k, name in enumerate(names):
                    out[idx, k] = frame.data[name][keep]
            return out, names

        pos, pn = scatter(POS, 3)
        if pn is None and frame.n:
            require(frame, ("x", "y", "z"), "grain")
        apps["position"].append(pos[None])
        apps["velocity"].append(scatter(VEL, 3)[0][None])
        apps["angular_velocity"].append(scatter(OMEGA, 3)[0][None])
        present = np.zeros(N, bool)
        present[idx] = True
        apps["present"].append(present[None])
        apps["step"].append(np.array([frame.step], np.int64))
        if frame.time is not None:
            t = frame.time
        elif self.dt is not None:
            t = frame.step * float(self.dt)
        else:
            t = np.nan
        apps["time"].append(np.array([t]))
        if "box" in apps:
            box = frame.box if frame.box is not None and frame.box.shape == apps["box"].ds.shape[1:] \
                else np.full(apps["box"].ds.shape[1:], np.nan)
            apps["box"].append(box[None])
        if rods:
            ax, an = scatter(AXIS, 3)
            q, qn = scatter(QUAT, 4)
            if an is None and qn is None and pick(frame, SQ_QUAT) is not None:
                q = scatter(SQ_QUAT, 4)[0]  # a LIGGGHTS superquadric dump: its own quaternion convention
                with np.errstate(invalid="ignore", divide="ignore"):
                    ax, q = superquadric_orientation(q / np.linalg.norm(q, axis=1, keepdims=True))
            nrm = np.linalg.norm(ax, axis=1, keepdims=True)
            with np.errstate(invalid="ignore", divide="ignore"):
                ax = ax / nrm
            apps["axis"].append(ax[None])
            nrm = np.linalg.norm(q, axis=1, keepdims=True)
            with np.errstate(invalid="ignore", divide="ignore"):
                q = q / nrm
            apps["quaternion"].append(q[None])

    def _atom_to_grain(self, atoms, frame, col):
        a = index_of(self.atom_ids, atoms, frame, col, "sphere atom id")
        return self.atom_body[a] if self.atom_body is not None else a

    def _write_contacts(self, sec: dict, rods: bool) -> None:
        capps = self.capps
        m = 0
        pf = sec.get("contacts")
        if pf is not None and pf.n:
            require(pf, ("id_i", "id_j", "fx", "fy", "fz"), "contacts")
            cp = contact_points(pf, rods)
            keep = np.ones(pf.n, bool)
            if rods and "body_i" in pf and "body_j" in pf:
                # spheres of a body being deleted below the orifice touch each other with ms_id = -1
                keep = (np.asarray(pf["body_i"]) >= 0) & (np.asarray(pf["body_j"]) >= 0)
                self.dropped_detached += int(pf.n - keep.sum())
            # each pair once: a pair listed twice (both orders, or by two ranks) keeps its first row
            first = first_of_pairs(np.asarray(pf["id_i"], np.int64), np.asarray(pf["id_j"], np.int64))
            self.dropped_duplicates += int((keep & ~first).sum())
            keep &= first
            ai = np.asarray(pf["id_i"], np.int64)[keep]
            aj = np.asarray(pf["id_j"], np.int64)[keep]
            # Prefer the atom dump's sphere -> body map: LIGGGHTS writes ms_id = -1 for a sphere whose
            # body is being deleted (left the domain) in the same step, while its atom id is still valid.
            if rods and self.atom_ids is None and "body_i" in pf and "body_j" in pf:
                gi = index_of(self.gid, np.asarray(pf["body_i"])[keep], pf, "body_i", "body id")
                gj = index_of(self.gid, np.asarray(pf["body_j"])[keep], pf, "body_j", "body id")
            elif rods and self.atom_ids is None:
                raise pf.error("rod contacts need body_i/body_j columns or the atom dump")
            else:
                gi = self._atom_to_grain(ai, pf, "id_i")
                gj = self._atom_to_grain(aj, pf, "id_j")
            # a sphere whose body was being removed in the map frame (/spheres/body = -1)
            ok = (gi >= 0) & (gj >= 0)
            self.dropped_detached += int(ok.size - ok.sum())
            rows = np.flatnonzero(keep)[ok]
            capps["i"].append(gi[ok])
            capps["j"].append(gj[ok])
            capps["force"].append(pf.columns(("fx", "fy", "fz"))[rows])
            capps["contact_point"].append(cp[rows])
            capps["wall"].append(np.zeros(rows.size, bool))
            capps["atom_i"].append(ai[ok])
            capps["atom_j"].append(aj[ok])
            capps["wall_mesh"].append(np.full(rows.size, -1, np.int64))
            m += rows.size
        wf = sec.get("wall_contacts")
        if wf is not None and wf.n:
            require(wf, ("id_i", "fx", "fy", "fz", "cx", "cy", "cz"), "wall contacts")
            ai = np.asarray(wf["id_i"], np.int64)
            gi = self._atom_to_grain(ai, wf, "id_i")
            ok = gi >= 0
            self.dropped_detached += int(ok.size - ok.sum())
            n_ok = int(ok.sum())
            capps["i"].append(gi[ok])
            capps["j"].append(np.full(n_ok, -1, np.int64))
            capps["force"].append(wf.columns(("fx", "fy", "fz"))[ok])
            capps["contact_point"].append(wf.columns(("cx", "cy", "cz"))[ok])
            capps["wall"].append(np.ones(n_ok, bool))
            capps["atom_i"].append(ai[ok])
            capps["atom_j"].append(np.full(n_ok, -1, np.int64))
            mesh = np.asarray(wf["mesh"], np.int64) if "mesh" in wf else np.full(wf.n, -1, np.int64)
            capps["wall_mesh"].append(mesh[ok])
            m += n_ok
        self.offsets.append(self.offsets[-1] + m)

    # ---------------------------------------------------------------- attrs
    def _write_attrs(self, nframes: int) -> None:
        a = self.h5.attrs
        res = self.resolved
        a["format"] = FORMAT
        a["format_version"] = FORMAT_VERSION
        a["scene_hash"] = str(get(res, "scene_hash", default="") or "")
        a["engine"] = str(get(res, "scene", "engine", default=None) or get(res, "engine", default="")
                          or "unknown")
        a["quaternion_convention"] = "wxyz"
        a["silowf_version"] = __version__
        a["source_files"] = [str(p) for ps, _ in self.roles.values() for p in ps]
        a["source_roles"] = json.dumps({r: str(ps[0]) if len(ps) == 1 else [str(p) for p in ps]
                                        for r, (ps, _) in self.roles.items()})
        a["dropped_duplicate_contacts"] = self.dropped_duplicates
        a["dropped_truncated_frames"] = len(self.dropped)
        a["dropped_detached_sphere_contacts"] = self.dropped_detached
        a["dropped_detached_atoms"] = self.dropped_detached_atoms
        a["dropped_truncated_frames_detail"] = json.dumps(self.dropped)
        a["n_frames"] = nframes
        a["n_grains"] = self.N
        a["dt_s"] = float(self.dt) if self.dt is not None else np.nan
        a["time_definition"] = ("ITEM: TIME if present (in SI), else step * dt_s (dt_s from scene.resolved.json, "
                                "else --dt)")
