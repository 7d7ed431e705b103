"""Reading ``trajectory.h5`` back: its layout check, :func:`open_trajectory`, :func:`read_trajectory`."""

from __future__ import annotations

import os
import stat
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import h5py
import numpy as np

from silowf.errors import DumpFormatError

__all__ = ["FORMAT", "FORMAT_VERSION", "Trajectory", "check_trajectory", "open_trajectory", "read_trajectory"]

FORMAT = "silowf-trajectory"
FORMAT_VERSION = 1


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


@contextmanager
def read_errors(path: str | os.PathLike, what: str) -> Iterator[None]:
    """HDF5 read errors (a corrupt or cut file) inside the block as a DumpFormatError naming ``path`` and
    ``what``."""
    try:
        yield
    except OSError as exc:
        raise DumpFormatError(f"{path}: {what} cannot be read (corrupt or truncated file)") from exc
