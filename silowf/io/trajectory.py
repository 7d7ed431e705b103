"""Engine dumps -> ``trajectory.h5`` (layout: ``docs/formats.md``), and reading it back.

Conversion streams the dumps frame by frame (memory bounded by a few frames), writes to
``<out>.tmp`` and renames it over ``<out>`` only when everything succeeded, so an existing
``trajectory.h5`` is never damaged by a failed conversion.
"""

from __future__ import annotations

import json
import os
import re
import stat
import warnings
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import h5py
import numpy as np

from silowf import __version__
from silowf.errors import DumpFormatError
from silowf.io.dumps import DumpFrame, DumpReader, TruncatedFrameWarning, read_timeseries

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "Trajectory",
    "check_trajectory",
    "convert_dumps",
    "convert_run",
    "open_trajectory",
    "read_trajectory",
]

FORMAT = "silowf-trajectory"
FORMAT_VERSION = 1

ROLES = ("atoms", "bodies", "contacts", "wall_contacts")
_STEM_ROLE = {
    "grains": "atoms", "atoms": "atoms", "particles": "atoms",
    "bodies": "bodies", "body": "bodies", "rods": "bodies",
    "contacts": "contacts", "pairs": "contacts", "pair_contacts": "contacts",
    "wall_contacts": "wall_contacts", "walls": "wall_contacts", "wall": "wall_contacts",
}
_CNAME = re.compile(r"^c_[^\[\]]+\[\d+\]$")

_UNITS = {
    "id": "1", "mass": "kg", "volume": "m^3", "length": "m", "diameter": "m",
    "step": "1", "time": "s", "position": "m", "velocity": "m/s", "axis": "1",
    "quaternion": "1", "angular_velocity": "rad/s", "present": "1", "box": "m",
    "body": "1", "atom_id": "1", "offset": "1", "i": "1", "j": "1", "force": "N",
    "contact_point": "m", "wall": "1", "atom_i": "1", "atom_j": "1", "wall_mesh": "1",
}
_TS_UNITS = {"time_s": "s", "discharged_mass_kg": "kg", "discharged_count": "1",
             "basal_force_N": "N", "n_atoms": "1", "ke_J": "J"}

_POS = (("x", "y", "z"), ("xu", "yu", "zu"))
_VEL = (("vx", "vy", "vz"),)
_OMEGA = (("omegax", "omegay", "omegaz"), ("wx", "wy", "wz"))
_QUAT = (("qw", "qx", "qy", "qz"), ("quatw", "quati", "quatj", "quatk"))
_AXIS = (("ax", "ay", "az"), ("ex", "ey", "ez"))


# ====================================================================== helpers
def _pick(frame: DumpFrame, options) -> tuple[str, ...] | None:
    for names in options:
        if all(n in frame.data for n in names):
            return names
    return None


def _load_json(obj, what: str) -> dict | None:
    if obj is None:
        return None
    if isinstance(obj, Mapping):
        return dict(obj)
    p = Path(obj)
    try:
        return json.loads(p.read_text())
    except OSError as exc:
        raise DumpFormatError(f"{p}: cannot read {what}: {exc.strerror}") from exc
    except ValueError as exc:
        raise DumpFormatError(f"{p}: {what} is not valid JSON: {exc}") from exc


def _get(d: Mapping | None, *path, default=None):
    cur: Any = d
    for k in path:
        if not isinstance(cur, Mapping) or k not in cur:
            return default
        cur = cur[k]
    return cur


def _first_header(path: Path) -> tuple[str, list[str]]:
    """(kind, raw column names) of the first frame of a dump."""
    with DumpReader(path, validate=False) as rd:
        h = rd._scan_header(0, 0)
        if h is None or isinstance(h, str):
            raise DumpFormatError(f"{path}: no complete frame header (empty or truncated dump)")
        return h.kind, h.names


def _classify(path: Path, columns: Mapping | None) -> tuple[str, list[str] | None]:
    """Role of a dump file and the column names to apply (None = keep the header's)."""
    kind, raw = _first_header(path)
    stem = path.name.split(".")[0].lower()
    if kind == "atoms":
        if _STEM_ROLE.get(stem) == "bodies":  # one atom per rod (superquadrics): a per-atom bodies dump
            return "bodies", (list(columns[stem]) if columns and stem in columns else None)
        return "atoms", None
    named = not all(_CNAME.match(n) for n in raw)
    role = None
    if columns and stem in columns:
        role = _STEM_ROLE.get(stem, stem)
        names = list(columns[stem])
        return role, names
    role = _STEM_ROLE.get(stem)
    if role is None:
        if "wall" in stem:
            role = "wall_contacts"
        elif "bod" in stem:
            role = "bodies"
        elif "contact" in stem or "pair" in stem:
            role = "contacts"
    if named:
        names = raw
        if role is None:
            s = set(raw)
            if {"id_i", "id_j"} <= s:
                role = "contacts"
            elif "id_i" in s:
                role = "wall_contacts"
            elif {"id", "x", "y", "z"} <= s:
                role = "bodies"
        if role is None:
            raise DumpFormatError(f"{path}: cannot tell what this local dump holds (columns {raw})")
        return role, None
    if not columns:
        raise DumpFormatError(
            f"{path}: local dump columns are only named c_ID[k]; pass the column list "
            "(dumps/columns.json) to interpret them"
        )
    if role is None:
        match = [k for k, v in columns.items() if len(v) == len(raw)]
        if len(match) != 1:
            raise DumpFormatError(
                f"{path}: cannot tell which column list of columns.json applies ({len(raw)} columns)"
            )
        role = _STEM_ROLE.get(match[0], match[0])
        return role, list(columns[match[0]])
    key = role if role in columns else None
    if key is None:
        raise DumpFormatError(f"{path}: columns.json has no '{role}' entry")
    return role, list(columns[key])


def _require(frame: DumpFrame, names: Iterable[str], role: str) -> None:
    missing = [n for n in names if n not in frame.data]
    if missing:
        raise DumpFormatError(
            f"{frame.path}: frame {frame.index} (timestep {frame.step}): the {role} dump lacks "
            f"column(s) {', '.join(missing)} (has {' '.join(frame.names)})"
        )


def _index_of(sorted_ids: np.ndarray, ids: np.ndarray, frame: DumpFrame, col: str,
              what: str) -> np.ndarray:
    """Rows of ``ids`` in ``sorted_ids``; unknown ids raise a DumpFormatError naming the line."""
    ids = np.asarray(ids)
    if ids.dtype.kind == "f":
        ids = ids.astype(np.int64)
    idx = np.searchsorted(sorted_ids, ids)
    idx_c = np.minimum(idx, max(len(sorted_ids) - 1, 0))
    ok = (idx < len(sorted_ids)) & (sorted_ids[idx_c] == ids) if len(sorted_ids) else np.zeros(len(ids), bool)
    if not np.all(ok):
        r = int(np.argmax(~ok))
        raise frame.error(f"id out of range: {col} = {int(ids[r])} is not a known {what}", row=r)
    return idx


# Only filters every HDF5 build decodes (h5dump, MATLAB, Julia, ParaView): gzip (deflate) + shuffle.
# LZF (an h5py-only filter) is no longer written; old LZF files are still read (h5py decodes LZF).
GZIP_LEVEL = 4


class _Appender:
    """Buffered appends to a resizable, chunked, compressed dataset (one write per chunk).

    ``nan_policy`` (float frame datasets): a chunk that is all NaN (every grain absent) is not
    written at all (it reads back as the NaN fill value); a chunk with less than
    ``NAN_COMPRESS_FRACTION`` NaN is stored with the compression filter skipped for that chunk
    (``write_direct_chunk`` with filter mask 1, what HDF5 itself does when a filter cannot shrink
    a chunk): DEM floats are noise to a compressor (deflate/lzf save < 10 % on them) while
    decompressing costs several times the read; chunks dominated by absent grains are
    compressed.  Every reader decodes such chunks transparently."""

    NAN_COMPRESS_FRACTION = 0.75

    def __init__(self, group: h5py.Group, name: str, shape_tail: tuple, dtype, chunk_rows: int,
                 compression, unit: str, fill=None, nan_policy: bool = False):
        kw = {}
        if compression == "lzf":  # not decodable by h5dump/MATLAB/Julia/ParaView: write gzip instead
            compression = "gzip"
        if compression == "gzip":
            # per-grain float frames (NaN policy, raw chunks written with filter mask 1 = deflate
            # skipped): deflate alone, level 1; every other dataset: shuffle + deflate level 4
            if nan_policy and np.dtype(dtype).kind == "f":
                kw["compression_opts"] = 1
            else:
                kw["compression_opts"] = GZIP_LEVEL
                kw["shuffle"] = True
        self.ds = group.create_dataset(
            name, shape=(0,) + shape_tail, maxshape=(None,) + shape_tail, dtype=dtype,
            chunks=(max(1, chunk_rows),) + shape_tail, compression=compression,
            fillvalue=fill, **kw,
        )
        self.ds.attrs["unit"] = unit
        self.chunk = max(1, chunk_rows)
        self.tail = shape_tail
        self.dtype = np.dtype(dtype)
        self.nan_policy = bool(nan_policy and compression is not None and self.dtype.kind == "f")
        if self.nan_policy:
            self.ds.attrs["chunk_storage"] = (
                "all-NaN chunks not stored (read as the NaN fill value); chunks with less than "
                f"{self.NAN_COMPRESS_FRACTION:.0%} NaN stored with the filter skipped"
            )
        self.buf: list[np.ndarray] = []
        self.nbuf = 0
        self.n = 0

    def append(self, arr: np.ndarray) -> None:
        if arr.shape[0] == 0:
            return
        self.buf.append(arr)
        self.nbuf += arr.shape[0]
        if self.nbuf >= self.chunk:
            self.flush()

    def flush(self) -> None:
        if not self.buf:
            return
        block = np.concatenate(self.buf) if len(self.buf) > 1 else self.buf[0]
        self.buf, self.nbuf = [], 0
        n0 = self.n
        self.n += block.shape[0]
        self.ds.resize(self.n, axis=0)
        if not self.nan_policy:
            self.ds[n0:self.n] = block
            return
        # chunk-aligned blocks (appends are flushed at chunk boundaries)
        for c0 in range(0, block.shape[0], self.chunk):
            part = block[c0:c0 + self.chunk]
            start = n0 + c0
            nan = np.isnan(part)
            frac = float(nan.mean()) if nan.size else 1.0
            if frac == 1.0:
                continue
            if frac >= self.NAN_COMPRESS_FRACTION or start % self.chunk:
                self.ds[start:start + part.shape[0]] = part
                continue
            if part.shape[0] < self.chunk:
                full = np.full((self.chunk,) + self.tail, np.nan, dtype=self.dtype)
                full[: part.shape[0]] = part
                part = full
            self.ds.id.write_direct_chunk(
                (start,) + (0,) * len(self.tail),
                np.ascontiguousarray(part, dtype=self.dtype).tobytes(), filter_mask=1,
            )


# ====================================================================== conversion
def convert_run(run_dir: str | os.PathLike, **kwargs) -> Path:
    """Convert ``RUN_DIR/dumps/*`` (+ ``scene.resolved.json``, ``dumps/columns.json``,
    ``dumps/timeseries.txt``) into ``RUN_DIR/trajectory.h5`` (atomically); returns its path."""
    run_dir = Path(run_dir)
    ddir = run_dir / "dumps"
    if not ddir.is_dir():
        raise DumpFormatError(f"{run_dir}: no dumps/ directory (nothing to convert)")
    paths = sorted(p for p in ddir.glob("*.dump") if p.is_file())
    if not paths:
        raise DumpFormatError(f"{ddir}: no *.dump files")
    cols = ddir / "columns.json"
    resolved = run_dir / "scene.resolved.json"
    ts = ddir / "timeseries.txt"
    return convert_dumps(
        paths, run_dir / "trajectory.h5",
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
) -> Path:
    """Convert dump files into one HDF5 trajectory ``out_h5`` (see ``docs/formats.md``).

    Roles are recognised from the file names (``grains``/``bodies``/``contacts``/
    ``wall_contacts``) or the content: ``dump custom`` = per-sphere atoms; ``dump local`` =
    bodies, pair contacts or wall contacts.  ``columns`` is ``columns.json`` (path or dict) naming
    the local dumps' ``c_ID[k]`` columns; ``resolved`` is ``scene.resolved.json`` (grain sizes,
    mass, dt, scene hash).  Frames missing from one of the files at the end (a truncated last
    frame) are dropped from all and recorded in the ``dropped_truncated_frames`` attrs.
    """
    out_h5 = Path(out_h5)
    tmp = out_h5.with_name(out_h5.name + ".tmp")
    paths = [Path(p) for p in dump_paths]
    for p in paths:
        if not p.is_file():
            raise DumpFormatError(f"{p}: no such dump file")
    columns_d = _load_json(columns, "column list")
    resolved_d = _load_json(resolved, "resolved scene")
    roles: dict[str, tuple[Path, list[str] | None]] = {}
    for p in paths:
        role, names = _classify(p, columns_d)
        if role not in ROLES:
            raise DumpFormatError(f"{p}: unknown dump role {role!r}")
        if role in roles:
            raise DumpFormatError(f"{p}: a second {role} dump (first: {roles[role][0]})")
        roles[role] = (p, names)
    if "atoms" not in roles and "bodies" not in roles:
        raise DumpFormatError("no grain dump among " + ", ".join(map(str, paths)))
    ts = read_timeseries(timeseries) if timeseries is not None else None
    out_h5.parent.mkdir(parents=True, exist_ok=True)
    try:
        with h5py.File(tmp, "w", rdcc_nbytes=64 << 20) as h5:
            _Converter(h5, roles, resolved_d, ts, contacts, compression).run()
        os.replace(tmp, out_h5)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise
    return out_h5


class _Converter:
    def __init__(self, h5, roles, resolved, ts, contacts, compression):
        self.h5 = h5
        self.roles = roles
        self.resolved = resolved
        self.ts = ts
        self.want_contacts = contacts and ("contacts" in roles or "wall_contacts" in roles)
        self.compression = compression
        self.dropped: list[dict] = []
        self.readers: dict[str, DumpReader] = {}

    # ---------------------------------------------------------------- setup
    def _open(self, role: str) -> DumpReader:
        path, names = self.roles[role]
        rd = DumpReader(path, names)
        rd.kind_atoms = _first_header(path)[0] == "atoms"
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
        prim = self._open(prim_role)
        prim_it = prim.frames()
        try:
            f0 = next(prim_it)
        except StopIteration:
            raise DumpFormatError(f"{prim.path}: no complete frame") from None
        if rods:
            _require(f0, ("id", "x", "y", "z"), "bodies")
        else:
            _require(f0, ("id",), "atom")
            if _pick(f0, _POS) is None:
                _require(f0, ("x", "y", "z"), "atom")
        ids = np.asarray(f0["id"], dtype=np.int64)
        order = np.argsort(ids, kind="stable")
        gid = ids[order]
        if gid.size > 1 and np.any(gid[1:] == gid[:-1]):
            r = int(order[np.flatnonzero(gid[1:] == gid[:-1])[0] + 1])
            raise f0.error(f"duplicate grain id {int(ids[r])}", row=r)
        self.gid = gid
        N = gid.size
        self.N = N

        # sphere -> grain map (rods) from the first atom frame
        self.atom_ids = None
        self.dropped_detached = 0
        self.dropped_detached_atoms = 0
        self.atom_body = None
        atoms_f0 = None
        if "atoms" in self.roles and rods:
            with DumpReader(*self.roles["atoms"]) as ard:
                it = ard.frames()
                try:
                    atoms_f0 = next(it)
                except StopIteration:
                    raise DumpFormatError(f"{ard.path}: no complete frame") from None
                _require(atoms_f0, ("id", "mol"), "atom")
                aid = np.asarray(atoms_f0["id"], dtype=np.int64)
                ao = np.argsort(aid, kind="stable")
                self.atom_ids = aid[ao]
                mol = np.asarray(atoms_f0["mol"])[ao]
                body = np.full(aid.size, -1, np.int64)  # -1: the sphere's body is being removed
                body[mol != -1] = _index_of(gid, mol[mol != -1], atoms_f0, "mol", "body id")
                self.atom_body = body
                if atoms_f0.step != f0.step:
                    warnings.warn(
                        f"{ard.path}: first frame is timestep {atoms_f0.step}, the bodies dump "
                        f"starts at {f0.step}; the sphere map uses the atom dump's first frame"
                    )
                atoms_f0 = _StaticAtoms(atoms_f0, ao)
                it.close()
        elif not rods or self.readers["bodies"].kind_atoms:
            self.atom_ids = gid  # spheres, or one atom per rod (superquadrics): atom id = grain id

        self._write_static(f0, atoms_f0, rods)

        # frame datasets
        fr = h5.create_group("frames")
        fr.attrs["first_step"] = int(f0.step)
        bytes_per_frame = max(1, N) * 3 * 8
        cf = int(max(1, min(256, (1 << 20) // bytes_per_frame)))
        comp = self.compression
        # per-grain float frame arrays: gzip level 1 (fast to decode where data are mostly
        # absent grains) with the NaN policy; the rest: shuffle + gzip level 4 (see _Appender)
        fcomp = "gzip" if comp is not None else None
        self.apps = {
            "step": _Appender(fr, "step", (), np.int64, 1024, comp, _UNITS["step"]),
            "time": _Appender(fr, "time", (), np.float64, 1024, comp, _UNITS["time"]),
            "position": _Appender(fr, "position", (N, 3), np.float64, cf, fcomp, "m", np.nan,
                                  nan_policy=True),
            "velocity": _Appender(fr, "velocity", (N, 3), np.float64, cf, fcomp, "m/s", np.nan,
                                  nan_policy=True),
            "angular_velocity": _Appender(fr, "angular_velocity", (N, 3), np.float64, cf, fcomp,
                                          "rad/s", np.nan, nan_policy=True),
            "present": _Appender(fr, "present", (N,), bool, cf * 8, comp, "1"),
        }
        if f0.box is not None:
            self.apps["box"] = _Appender(fr, "box", f0.box.shape, np.float64, 1024, comp, "m")
        if rods:
            self.apps["axis"] = _Appender(fr, "axis", (N, 3), np.float64, cf, fcomp, "1", np.nan,
                                          nan_policy=True)
            self.apps["quaternion"] = _Appender(fr, "quaternion", (N, 4), np.float64, cf, fcomp,
                                                "1", np.nan, nan_policy=True)
        self.dt = _get(self.resolved, "deck", "dt_s", default=None)
        if self.dt is None:
            self.dt = _get(self.resolved, "time", "dt_s", default=None)

        secondaries = []
        if self.want_contacts:
            cg = h5.create_group("contacts")
            ccf = 1 << 15
            self.capps = {
                "i": _Appender(cg, "i", (), np.int64, ccf, comp, "1"),
                "j": _Appender(cg, "j", (), np.int64, ccf, comp, "1"),
                "force": _Appender(cg, "force", (3,), np.float64, ccf, comp, "N"),
                "contact_point": _Appender(cg, "contact_point", (3,), np.float64, ccf, comp, "m"),
                "wall": _Appender(cg, "wall", (), bool, ccf, comp, "1"),
                "atom_i": _Appender(cg, "atom_i", (), np.int64, ccf, comp, "1"),
                "atom_j": _Appender(cg, "atom_j", (), np.int64, ccf, comp, "1"),
                "wall_mesh": _Appender(cg, "wall_mesh", (), np.int64, ccf, comp, "1"),
            }
            self.offsets = [0]
            for role in ("contacts", "wall_contacts"):
                if role in self.roles:
                    if role == "wall_contacts" and rods and self.atom_ids is None:
                        raise DumpFormatError(
                            f"{self.roles[role][0]}: wall contacts of rods need the atom dump "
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
                                     "reason": f"no matching frame in {self.roles[role][0]}"})
            warnings.warn(
                f"{self.roles[role][0]} ends before {prim.path}: dropping its last "
                f"{extra_dropped} frame(s) so all datasets share the same frames",
                TruncatedFrameWarning,
            )
        # any secondary frames beyond the primary's end
        for role, it in secondaries:
            for sf in it:
                self.dropped.append({"file": str(self.roles[role][0]), "frame": sf.index,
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
                ds.attrs["unit"] = _TS_UNITS.get(k, "")
        self._write_attrs(nwritten)

    # ---------------------------------------------------------------- static data
    def _write_static(self, f0: DumpFrame, atoms_f0, rods: bool) -> None:
        h5, N, res = self.h5, self.N, self.resolved
        g = h5.create_group("grains")
        shape = _get(res, "grains", "shape", default=None) or ("rod" if rods else "sphere")
        g.attrs["shape"] = str(shape)
        g.attrs["representation"] = (_get(res, "grains", "representation", default=None)
                                     or ("multisphere" if rods else "sphere"))
        order = np.argsort(np.asarray(f0["id"], dtype=np.int64), kind="stable")

        def per_grain(key: str, fallback):
            v = _get(res, "grains", key, default=None)
            if v is not None:
                arr = np.asarray(v, dtype=np.float64)
                if arr.ndim == 0:
                    return np.full(N, float(arr)), "scene.resolved.json"
                if arr.shape == (N,):
                    return arr, "scene.resolved.json"
            fb = fallback()
            return (fb, "dump") if fb is not None else (np.full(N, np.nan), "unknown")

        def dump_mass():
            if "mass" in f0.data:
                return np.asarray(f0["mass"], dtype=np.float64)[order]
            return None

        def dump_diam():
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
        length, src_l = per_grain("length_m", lambda: diam.copy() if not rods else None)
        vol, src_v = per_grain(
            "volume_m3", lambda: (np.pi / 6.0) * diam**3 if not rods else None
        )
        for name, data in (("id", self.gid), ("mass", mass), ("volume", vol), ("length", length),
                           ("diameter", diam)):
            ds = g.create_dataset(name, data=data)
            ds.attrs["unit"] = _UNITS[name]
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
            _require(frame, ("id", "x", "y", "z"), "bodies")
        if frame.n:
            idx = _index_of(self.gid, frame["id"], frame, "id",
                            "grain (not in the first frame)" if not rods else "body (not in the first frame)")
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

        def scatter(options, width):
            out = np.full((N, width), np.nan)
            names = _pick(frame, options)
            if names is not None and frame.n:
                for k, name in enumerate(names):
                    out[idx, k] = frame.data[name][keep]
            return out, names

        pos, pn = scatter(_POS, 3)
        if pn is None and frame.n:
            _require(frame, ("x", "y", "z"), "grain")
        apps["position"].append(pos[None])
        apps["velocity"].append(scatter(_VEL, 3)[0][None])
        apps["angular_velocity"].append(scatter(_OMEGA, 3)[0][None])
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
            ax, _ = scatter(_AXIS, 3)
            nrm = np.linalg.norm(ax, axis=1, keepdims=True)
            with np.errstate(invalid="ignore", divide="ignore"):
                ax = ax / nrm
            apps["axis"].append(ax[None])
            q, _ = scatter(_QUAT, 4)
            nrm = np.linalg.norm(q, axis=1, keepdims=True)
            with np.errstate(invalid="ignore", divide="ignore"):
                q = q / nrm
            apps["quaternion"].append(q[None])

    def _atom_to_grain(self, atoms, frame, col):
        a = _index_of(self.atom_ids, atoms, frame, col, "sphere atom id")
        return self.atom_body[a] if self.atom_body is not None else a

    def _write_contacts(self, sec: dict, rods: bool) -> None:
        capps = self.capps
        m = 0
        pf = sec.get("contacts")
        if pf is not None and pf.n:
            _require(pf, ("id_i", "id_j", "fx", "fy", "fz", "cx", "cy", "cz"), "contacts")
            keep = np.ones(pf.n, bool)
            if rods and "body_i" in pf and "body_j" in pf:
                # spheres of a body being deleted below the orifice touch each other with ms_id = -1
                keep = (np.asarray(pf["body_i"]) >= 0) & (np.asarray(pf["body_j"]) >= 0)
                self.dropped_detached += int(pf.n - keep.sum())
            ai = np.asarray(pf["id_i"], np.int64)[keep]
            aj = np.asarray(pf["id_j"], np.int64)[keep]
            # Prefer the atom dump's sphere -> body map: LIGGGHTS writes ms_id = -1 for a sphere whose
            # body is being deleted (left the domain) in the same step, while its atom id is still valid.
            if rods and self.atom_ids is None and "body_i" in pf and "body_j" in pf:
                gi = _index_of(self.gid, np.asarray(pf["body_i"])[keep], pf, "body_i", "body id")
                gj = _index_of(self.gid, np.asarray(pf["body_j"])[keep], pf, "body_j", "body id")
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
            capps["contact_point"].append(pf.columns(("cx", "cy", "cz"))[rows])
            capps["wall"].append(np.zeros(rows.size, bool))
            capps["atom_i"].append(ai[ok])
            capps["atom_j"].append(aj[ok])
            capps["wall_mesh"].append(np.full(rows.size, -1, np.int64))
            m += rows.size
        wf = sec.get("wall_contacts")
        if wf is not None and wf.n:
            _require(wf, ("id_i", "fx", "fy", "fz", "cx", "cy", "cz"), "wall contacts")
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
        a["scene_hash"] = str(_get(res, "scene_hash", default="") or "")
        a["engine"] = str(_get(res, "scene", "engine", default=None) or _get(res, "engine", default="")
                          or "unknown")
        a["quaternion_convention"] = "wxyz"
        a["silowf_version"] = __version__
        a["source_files"] = [str(p) for p, _ in self.roles.values()]
        a["source_roles"] = json.dumps({r: str(p) for r, (p, _) in self.roles.items()})
        a["dropped_truncated_frames"] = len(self.dropped)
        a["dropped_detached_sphere_contacts"] = self.dropped_detached
        a["dropped_detached_atoms"] = self.dropped_detached_atoms
        a["dropped_truncated_frames_detail"] = json.dumps(self.dropped)
        a["n_frames"] = nframes
        a["n_grains"] = self.N
        a["dt_s"] = float(self.dt) if self.dt is not None else np.nan
        a["time_definition"] = "ITEM: TIME if present, else step * dt_s (dt_s from scene.resolved.json)"


class _StaticAtoms:
    """What the converter keeps of the first atom frame (rods): radii in sorted-id order."""

    def __init__(self, frame: DumpFrame, order: np.ndarray):
        self.radius = (np.asarray(frame["radius"], dtype=np.float64)[order]
                       if "radius" in frame.data else None)


# ====================================================================== reading
class Trajectory:
    """An HDF5 trajectory loaded into memory.

    Groups are dicts of numpy arrays: ``grains``, ``frames``, ``spheres`` (rods) and ``contacts``
    (if stored), ``timeseries`` (if stored); ``attrs`` holds the file attributes.  Item access
    looks up ``"group/name"`` or a bare name in ``frames`` then ``grains`` (``tr["position"]``).
    """

    def __init__(self, path, attrs, groups, group_attrs):
        self.path = Path(path)
        self.attrs = attrs
        self.groups = groups
        self.group_attrs = group_attrs
        self.grains = groups.get("grains", {})
        self.frames = groups.get("frames", {})
        self.spheres = groups.get("spheres")
        self.contacts = groups.get("contacts")
        self.timeseries = groups.get("timeseries")

    @property
    def n_frames(self) -> int:
        return int(self.frames["step"].shape[0])

    @property
    def n_grains(self) -> int:
        return int(self.grains["id"].shape[0])

    @property
    def shape(self) -> str:
        return str(self.group_attrs.get("grains", {}).get("shape", ""))

    def __getitem__(self, key: str) -> np.ndarray:
        if "/" in key:
            g, _, name = key.strip("/").partition("/")
            return self.groups[g][name]
        for g in ("frames", "grains"):
            if key in self.groups.get(g, {}):
                return self.groups[g][key]
        raise KeyError(key)

    def __contains__(self, key: str) -> bool:
        try:
            self[key]
            return True
        except KeyError:
            return False

    def keys(self):
        return [f"{g}/{k}" for g, d in self.groups.items() for k in d]

    def frame_contacts(self, f: int) -> dict[str, np.ndarray]:
        """Contact arrays of frame ``f``."""
        if self.contacts is None:
            raise KeyError("no contacts stored")
        off = self.contacts["offset"]
        a, b = int(off[f]), int(off[f + 1])
        return {k: v[a:b] for k, v in self.contacts.items() if k != "offset"}

    def __repr__(self) -> str:
        return (f"Trajectory({str(self.path)!r}, shape={self.shape!r}, frames={self.n_frames}, "
                f"grains={self.n_grains})")


#: what :func:`check_trajectory` requires of a file: ``group -> (required, {dataset: (dtype kinds,
#: shape, required in its group)})``.  Shape entries are sizes or the names F (frames), N (grains),
#: M (contact rows), S (sphere atoms), "F+1" and "B" (2 or 3: box bounds with or without tilt).
_LAYOUT: dict[str, tuple[bool, dict[str, tuple[str, tuple, bool]]]] = {
    "grains": (True, {
        "id": ("iu", ("N",), True), "mass": ("f", ("N",), True), "volume": ("f", ("N",), True),
        "length": ("f", ("N",), True), "diameter": ("f", ("N",), True),
    }),
    "frames": (True, {
        "step": ("iu", ("F",), True), "time": ("f", ("F",), True),
        "position": ("f", ("F", "N", 3), True), "velocity": ("f", ("F", "N", 3), True),
        "present": ("b", ("F", "N"), True), "angular_velocity": ("f", ("F", "N", 3), False),
        "axis": ("f", ("F", "N", 3), False), "quaternion": ("f", ("F", "N", 4), False),
        "box": ("f", ("F", 3, "B"), False),
    }),
    "spheres": (False, {"atom_id": ("iu", ("S",), True), "body": ("iu", ("S",), True)}),
    "contacts": (False, {
        "i": ("iu", ("M",), True), "j": ("iu", ("M",), True), "offset": ("iu", ("F+1",), True),
        "force": ("f", ("M", 3), True), "contact_point": ("f", ("M", 3), False),
        "wall": ("b", ("M",), False), "atom_i": ("iu", ("M",), False),
        "atom_j": ("iu", ("M",), False), "wall_mesh": ("iu", ("M",), False),
    }),
}
_KIND_NAMES = {"iu": "integer", "f": "float", "b": "bool"}


def check_trajectory(f: h5py.File, path: str | os.PathLike) -> tuple[int, int]:
    """Check an open ``trajectory.h5`` against the layout of ``docs/formats.md``: the ``format`` and
    ``format_version`` attributes, the presence, dtypes and mutually consistent shapes of the datasets,
    increasing ``frames/step`` and consistent ``contacts/offset``.  Returns (F, N); raises
    :class:`DumpFormatError` naming the file and what was expected."""
    fmt = _attr(f.attrs.get("format"))
    if fmt != FORMAT:
        raise DumpFormatError(f"{path}: not a silowf trajectory (attribute format = {fmt!r}, "
                              f"expected {FORMAT!r})")
    ver = _attr(f.attrs.get("format_version"))
    if isinstance(ver, bool) or not isinstance(ver, (int, np.integer)) or not 1 <= ver <= FORMAT_VERSION:
        raise DumpFormatError(f"{path}: format_version {ver!r} is not one this silowf reads "
                              f"(1 to {FORMAT_VERSION}); convert the dumps again with 'silowf parse'")
    sizes: dict[str, int] = {}
    for gname, (g_required, datasets) in _LAYOUT.items():
        grp = f.get(gname)
        if grp is None and not g_required:
            continue
        if not isinstance(grp, h5py.Group):
            raise DumpFormatError(f"{path}: no /{gname} group (expected a silowf trajectory; "
                                  "convert the dumps again with 'silowf parse')")
        for name, (kinds, shape, required) in datasets.items():
            ds = grp.get(name)
            where = f"{path}: /{gname}/{name}"
            if ds is None and not required:
                continue
            if not isinstance(ds, h5py.Dataset):
                raise DumpFormatError(f"{where} is missing (expected a dataset of shape "
                                      f"({', '.join(map(str, shape))}))")
            if ds.dtype.kind not in kinds:
                raise DumpFormatError(f"{where} has dtype {ds.dtype}, expected {_KIND_NAMES[kinds]}")
            if len(ds.shape) != len(shape):
                raise DumpFormatError(f"{where} has shape {ds.shape}, expected "
                                      f"({', '.join(map(str, shape))})")
            for want, got in zip(shape, ds.shape):
                if isinstance(want, int):
                    ok = got == want
                elif want == "B":
                    ok = got in (2, 3)
                elif want == "F+1":
                    ok = got == sizes.setdefault("F", got - 1) + 1
                else:
                    ok = got == sizes.setdefault(want, got)
                if not ok:
                    expect = {k: v for k, v in sizes.items() if k in "FNMS"}
                    raise DumpFormatError(
                        f"{where} has shape {ds.shape}, inconsistent with the other datasets "
                        f"(expected ({', '.join(map(str, shape))}) with "
                        f"{', '.join(f'{k} = {v}' for k, v in expect.items())})"
                    )
    step = f["frames/step"][()]
    if step.size > 1 and np.any(np.diff(step) <= 0):
        k = int(np.argmax(np.diff(step) <= 0)) + 1
        raise DumpFormatError(f"{path}: /frames/step is not increasing (frame {k}: timestep "
                              f"{int(step[k])} after {int(step[k - 1])})")
    if "contacts" in f:
        off = f["contacts/offset"][()]
        m = f["contacts/i"].shape[0]
        if off[0] != 0 or off[-1] != m or np.any(np.diff(off) < 0):
            raise DumpFormatError(f"{path}: /contacts/offset must rise from 0 to the {m} contact "
                                  f"rows (found {int(off[0])} ... {int(off[-1])}"
                                  f"{', decreasing' if np.any(np.diff(off) < 0) else ''})")
    return sizes["F"], sizes["N"]


def open_trajectory(path: str | os.PathLike) -> h5py.File:
    """Open ``trajectory.h5`` read-only and check it (:func:`check_trajectory`); the caller closes it.
    Raises :class:`DumpFormatError` naming the file if it cannot be read or is not a trajectory."""
    path = Path(path)
    try:
        st = path.stat()
    except OSError as exc:
        raise DumpFormatError(f"{path}: cannot read the trajectory: {exc.strerror}") from exc
    if not stat.S_ISREG(st.st_mode):
        raise DumpFormatError(f"{path}: not a regular file (expected the trajectory.h5 written by "
                              "'silowf parse')")
    try:
        f = h5py.File(path, "r")
    except (OSError, ValueError) as exc:
        raise DumpFormatError(f"{path}: not a readable HDF5 file (expected the trajectory.h5 "
                              "written by 'silowf parse')") from exc
    try:
        check_trajectory(f, path)
    except OSError as exc:  # an HDF5 object that cannot be read
        f.close()
        raise DumpFormatError(f"{path}: cannot be read (corrupt or truncated HDF5 file)") from exc
    except BaseException:
        f.close()
        raise
    return f


def read_trajectory(path: str | os.PathLike, *, contacts: bool = True,
                    frames: slice | None = None) -> Trajectory:
    """Load ``trajectory.h5`` (``frames`` selects a slice of frames; ``contacts=False`` skips the
    contact arrays).  Raises :class:`DumpFormatError` if it is not a valid silowf trajectory."""
    path = Path(path)
    with open_trajectory(path) as f:
        attrs = {k: _attr(v) for k, v in f.attrs.items()}
        groups: dict[str, dict[str, np.ndarray]] = {}
        gattrs: dict[str, dict] = {}
        for gname, grp in f.items():
            if not isinstance(grp, h5py.Group):
                continue
            if gname == "contacts" and not contacts:
                continue
            gattrs[gname] = {k: _attr(v) for k, v in grp.attrs.items()}
            d = {}
            for name, ds in grp.items():
                if not isinstance(ds, h5py.Dataset):
                    continue
                if gname == "frames" and frames is not None and ds.ndim >= 1:
                    d[name] = ds[frames]
                else:
                    d[name] = ds[()]
            groups[gname] = d
        if frames is not None and "contacts" in groups:
            off = groups["contacts"]["offset"]
            nf = f["frames/step"].shape[0]
            sl = range(nf)[frames]
            if sl.step == 1 or len(sl) <= 1:
                a = int(off[sl.start]) if len(sl) else 0
                b = int(off[sl.stop]) if len(sl) else 0
                c = {k: v[a:b] for k, v in groups["contacts"].items() if k != "offset"}
                c["offset"] = off[sl.start: sl.start + len(sl) + 1] - a if len(sl) else np.zeros(1, np.int64)
                groups["contacts"] = c
            else:
                raise ValueError("frames with a step > 1 cannot be combined with contacts=True")
    return Trajectory(path, attrs, groups, gattrs)


def _attr(v):
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.ndarray) and v.dtype.kind in "OSU":
        return [x.decode() if isinstance(x, bytes) else str(x) for x in v.tolist()]
    if isinstance(v, np.generic):
        return v.item()
    return v
