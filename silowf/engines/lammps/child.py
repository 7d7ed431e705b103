"""Child process of the LAMMPS engine: ``python -m silowf.engines.lammps.child RUN_DIR``.

Runs ``RUN_DIR/in.silo`` with the PyPI ``lammps`` module and prints, on stdout, the same screen lines as
the LIGGGHTS deck: ``SILOWF_PHASE …``, ``SILOWF_SETTLED time=… ke=…``, ``SILOWF_STOPPED time=…``
(nothing discharged for clog_time), ``SILOWF_DONE time=… atoms=… discharged=…``, a thermo row
``step time atoms ke discharged_mass`` per chunk and, on failure, LAMMPS' own ``ERROR: …`` line.
LAMMPS' screen is off; its log is ``log.lammps``.

The phase loop (fill → settle until the kinetic energy falls below the threshold → open → discharge
until empty or stopped) is the LIGGGHTS deck's ``phases.j2`` written in Python; the numbers come from
``lammps_plan.json``. The input's ``# @block NAME`` sections are executed at the matching points.

The orifice rim — the circle where the base plate ends — is a line contact that LAMMPS' region walls
cannot represent (a region wall only has faces; see docs/lammps.md). :class:`RimContact` computes it, with
the same linear spring–dashpot, tangential history and Coulomb limit as ``pair granular`` (hooke,
damping coeff_restitution, linear_history with xt = 1), in a ``fix external`` callback every step.
Its state lives in the per-atom array ``d2_rim`` so it migrates with atoms between MPI ranks.
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import re
import sys
from pathlib import Path

import numpy as np

_BLOCK = re.compile(r"^# @block (\w+)\s*$", re.M)


def split_blocks(text: str) -> dict[str, str]:
    """The ``# @block NAME`` sections of an input (text before the first block is a comment header)."""
    parts = _BLOCK.split(text)
    return {parts[k]: parts[k + 1] for k in range(1, len(parts) - 1, 2)}


class RimContact:
    """Contact of spheres with the orifice rim: the circle of radius R_o in the plane z = 0.

    A sphere whose centre lies inside the orifice (r < R_o) and within its radius a of the circle touches
    the rim at the circle's nearest point; spheres with r ≥ R_o touch the plate's face instead (region
    wall), so the two are complementary exactly as the nearest point of LIGGGHTS' annulus mesh is.
    Force on the grain: F_n = kn δ − η_n v_n along n (rim → centre), tangential spring ξ with
    F_t = −kt ξ − η_t v_t, limited to μ|F_n| (ξ rescaled as LAMMPS' linear_history does); torque
    (−dist n) × F_t. η = m_p · gamman(grain–wall), the wall's effective mass being the grain's (the body's
    for a rod).
    """

    def __init__(self, lmp, p: dict):
        self.lmp = lmp
        self.R = float(p["radius"])
        self.a = float(p["grain_radius"])
        self.kn, self.kt = float(p["kn"]), float(p["kt"])
        self.eta_n, self.eta_t = float(p["eta_n"]), float(p["eta_t"])
        self.mu, self.dt = float(p["mu"]), float(p["dt"])
        self.prev: list[tuple[int, int]] = []  # (local index, atom id) of last step's rim contacts
        self.prev_nlocal = -1
        self._tags = None
        self.margin = 0.5 * self.a
        self.cand = np.zeros(0, dtype=np.int64)
        self.cand_list: list[int] = []
        self.cand_tags: np.ndarray | None = None
        self.cand_nlocal = -1
        self.valid_steps = 0
        self.rebuilds = 0
        self.calls = 0
        self.contacts = 0
        self.error: BaseException | None = None
        self._views: dict[str, tuple[tuple[int, int], np.ndarray]] = {}
        # a private prototype: the module re-sets the shared function's restype on every extract_atom()
        proto = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_void_p, ctypes.c_char_p)
        self._extract = proto(("lammps_extract_atom", lmp.lib))
        self._handle = lmp.lmp

    def attach(self, fix_id: str) -> None:
        """Register with ``fix external`` directly (the module's generic wrapper builds new ctypes array
        types on every call, which costs more than the contact computation itself)."""
        lmp = self.lmp
        self._cfunc = lmp.FIX_EXTERNAL_CALLBACK_FUNC(self._raw)
        lmp.callback[fix_id] = {"function": self._cfunc, "caller": None}
        lmp.lib.lammps_set_fix_external_callback(lmp.lmp, fix_id.encode(), self._cfunc, None)

    def _array(self, name: str, base: int | None, nlocal: int, ncol: int) -> np.ndarray | None:
        if not base:
            return None
        key = (base, nlocal)
        hit = self._views.get(name)
        if hit is not None and hit[0] == key:
            return hit[1]
        arr = np.ctypeslib.as_array(ctypes.cast(base, ctypes.POINTER(ctypes.c_double)), shape=(nlocal, ncol))
        self._views[name] = (key, arr)
        return arr

    def _tag_array(self, base: int | None, nlocal: int) -> np.ndarray | None:
        if not base:
            return None
        hit = self._views.get("tag")
        if hit is not None and hit[0] == (base, nlocal):
            return hit[1]
        ctype = self.lmp.c_tagint
        arr = np.ctypeslib.as_array(ctypes.cast(base, ctypes.POINTER(ctype)), shape=(nlocal,))
        self._views["tag"] = ((base, nlocal), arr)
        return arr

    def _atom_array(self, name: bytes, nlocal: int, ncol: int) -> np.ndarray | None:
        p = self._extract(self._handle, name)
        if not p:
            return None
        return self._array(name.decode(), ctypes.cast(p, ctypes.POINTER(ctypes.c_void_p))[0], nlocal, ncol)

    def _raw(self, caller, ntimestep, nlocal, tag_ptr, x_ptr, fext_ptr):
        if self.error is not None or nlocal == 0:
            return
        try:
            x = self._array("x", ctypes.cast(x_ptr[0], ctypes.c_void_p).value, nlocal, 3)
            fext = self._array("fext", ctypes.cast(fext_ptr[0], ctypes.c_void_p).value, nlocal, 3)
            self._tags = self._tag_array(ctypes.cast(tag_ptr, ctypes.c_void_p).value, nlocal)
            self(None, ntimestep, nlocal, None, x, fext)
        except BaseException as e:  # an exception must not vanish inside a C callback
            self.error = e

    def _rebuild(self, x: np.ndarray, nlocal: int) -> None:
        """Candidates for rim contact: centres within ``margin`` of the zone where a contact is possible
        (|z| < a, r < R_o). Valid for as many steps as the fastest grain needs to cross half the margin;
        rebuilt earlier if atoms were reordered, deleted or migrated (checked by atom id each step)."""
        a, R, m = self.a, self.R, self.margin
        near = np.flatnonzero(np.abs(x[:, 2]) < a + m)
        if near.size:
            xy = x[near, 0:2]
            near = near[np.einsum("ij,ij->i", xy, xy) < (R + m) * (R + m)]
        self.cand = near
        self.cand_list = near.tolist()
        tags = self._tags
        self.cand_tags = tags[near].copy() if tags is not None else None
        self.cand_nlocal = nlocal
        v = self._atom_array(b"v", nlocal, 3)
        vmax = math.sqrt(float(np.max(np.einsum("ij,ij->i", v, v)))) if v is not None and nlocal else 0.0
        self.valid_steps = max(1, min(200, int(0.5 * m / max(vmax * self.dt, 1e-300))))
        self.rebuilds += 1

    def _candidates_valid(self, nlocal: int) -> bool:
        if self.valid_steps <= 0 or nlocal != self.cand_nlocal or self.cand_tags is None:
            return False
        return bool(np.array_equal(self._tags[self.cand], self.cand_tags))

    def __call__(self, caller, ntimestep, nlocal, tag, x, fext):
        """Add the rim forces of this step (``fext``: forces added by fix external; torques go straight
        into LAMMPS' torque array). Only the candidates of a short-lived list are examined, with scalar
        arithmetic: there are only a few rim contacts at a time, and numpy's per-call cost would dominate
        the step of a small silo."""
        self.calls += 1
        if self.prev or self.prev_nlocal < 0:
            fext[:] = 0.0
        a, R = self.a, self.R
        if tag is not None:
            self._tags = tag
        if not self._candidates_valid(nlocal):
            self._rebuild(x, nlocal)
        self.valid_steps -= 1
        found = []
        if self.cand_list:
            for i, (px, py, pz) in zip(self.cand_list, x[self.cand].tolist()):
                if -a < pz < a:
                    r = math.sqrt(px * px + py * py)
                    dr = R - r
                    d2 = dr * dr + pz * pz
                    if r < R and d2 < a * a and r > 0.0:
                        found.append((i, px, py, pz, r, math.sqrt(d2)))
        prev = self.prev
        if not found and not prev:
            self.prev_nlocal = nlocal
            return
        state = self._atom_array(b"d2_rim", nlocal, 7)  # (nlocal, 7): ξ, F, flag
        if state is None:
            return
        tags = self._tags
        now = {f[0] for f in found}
        if prev:  # clear the state of grains that have left the rim since the last step
            if nlocal == self.prev_nlocal and tags is not None and all(int(tags[i]) == t for i, t in prev):
                stale = [i for i, _ in prev if i not in now]
            else:  # atoms were reordered or deleted: find flagged ones
                stale = [i for i in np.flatnonzero(state[:, 6] > 0).tolist() if i not in now]
            for i in stale:
                state[i] = 0.0
        self.prev = [(i, int(tags[i])) for i in now] if tags is not None else []
        self.prev_nlocal = nlocal
        if not found:
            return
        self.contacts += len(found)
        v = self._atom_array(b"v", nlocal, 3)
        om = self._atom_array(b"omega", nlocal, 3)
        torque = self._atom_array(b"torque", nlocal, 3)
        kn, kt, en, et, mu, dt = self.kn, self.kt, self.eta_n, self.eta_t, self.mu, self.dt
        friction = mu > 0 and kt > 0
        idx = np.fromiter((f[0] for f in found), dtype=np.intp, count=len(found))
        vs, ws, hs = v[idx].tolist(), om[idx].tolist(), state[idx, 0:3].tolist()
        forces, torques, states = [], [], []
        for (_i, px, py, pz, r, dist), (vx, vy, vz), (wx, wy, wz), (hx, hy, hz) in zip(found, vs, ws, hs):
            # unit normal n from the rim point (R px/r, R py/r, 0) to the centre
            nx, ny, nz = (px - R * px / r) / dist, (py - R * py / r) / dist, pz / dist
            delta = a - dist
            # velocity of the grain's contact point (−dist n from the centre); the rim is at rest
            cx, cy, cz = wy * nz - wz * ny, wz * nx - wx * nz, wx * ny - wy * nx
            vcx, vcy, vcz = vx - dist * cx, vy - dist * cy, vz - dist * cz
            vn = vcx * nx + vcy * ny + vcz * nz
            fn = kn * delta - en * vn
            fx, fy, fz = fn * nx, fn * ny, fn * nz
            tqx = tqy = tqz = 0.0
            if friction:
                vtx, vty, vtz = vcx - vn * nx, vcy - vn * ny, vcz - vn * nz
                old = math.sqrt(hx * hx + hy * hy + hz * hz)
                if old > 0.0:  # rotate the spring into the current tangent plane, keep its length
                    hn = hx * nx + hy * ny + hz * nz
                    hx, hy, hz = hx - hn * nx, hy - hn * ny, hz - hn * nz
                    new = math.sqrt(hx * hx + hy * hy + hz * hz)
                    if new > 0.0:
                        s = old / new
                        hx, hy, hz = hx * s, hy * s, hz * s
                hx, hy, hz = hx + dt * vtx, hy + dt * vty, hz + dt * vtz
                tx, ty, tz = -kt * hx - et * vtx, -kt * hy - et * vty, -kt * hz - et * vtz
                mag = math.sqrt(tx * tx + ty * ty + tz * tz)
                crit = mu * abs(fn)
                if mag > crit:
                    s = crit / mag
                    tx, ty, tz = tx * s, ty * s, tz * s
                    hx, hy, hz = -(tx + et * vtx) / kt, -(ty + et * vty) / kt, -(tz + et * vtz) / kt
                fx, fy, fz = fx + tx, fy + ty, fz + tz
                # torque (−dist n) × F_t
                tqx, tqy, tqz = -dist * (ny * tz - nz * ty), -dist * (nz * tx - nx * tz), -dist * (nx * ty - ny * tx)
            forces.append((fx, fy, fz))
            torques.append((tqx, tqy, tqz))
            states.append((hx, hy, hz, fx, fy, fz, 1.0))
        fext[idx] = forces
        torque[idx] += torques
        state[idx] = states


def write_rigid_infile(lmp, plan: dict, path: Path, rank: int) -> None:
    """Per-rod mass, centre of mass and space-frame inertia tensor of the exact spherocylinder."""
    n = int(lmp.get_natoms())
    x = np.ctypeslib.as_array(lmp.gather_atoms("x", 1, 3)).reshape(n, 3)
    v = np.ctypeslib.as_array(lmp.gather_atoms("v", 1, 3)).reshape(n, 3)
    mol = np.ctypeslib.as_array(lmp.gather_atoms("molecule", 0, 1)).astype(np.int64)
    if rank != 0:
        return
    r = plan["rigid"]
    order = np.lexsort((np.arange(n), mol))  # by molecule, template order within
    mols, start = np.unique(mol[order], return_index=True)
    k = r["n_spheres"]
    lines = [f"# silowf: exact spherocylinder mass and inertia of each rod\n{len(mols)}"]
    for m_id, s in zip(mols, start):
        pts = x[order[s:s + k]]
        com = pts.mean(axis=0)
        vcm = v[order[s:s + k]].mean(axis=0)
        ax = pts[-1] - pts[0]
        ax /= np.linalg.norm(ax)
        inertia = r["inertia_perp"] * np.eye(3) + (r["inertia_axial"] - r["inertia_perp"]) * np.outer(ax, ax)
        vals = [r["mass"], *com, inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2],
                inertia[1, 2], *vcm, 0.0, 0.0, 0.0]
        lines.append(f"{int(m_id)} " + " ".join(repr(float(v)) for v in vals) + " 0 0 0")
    path.write_text("\n".join(lines) + "\n")


class Run:
    def __init__(self, lmp, plan: dict, blocks: dict[str, str], rank: int):
        self.lmp, self.plan, self.blocks, self.rank = lmp, plan, blocks, rank
        self.rim: RimContact | None = None

    def say(self, text: str) -> None:
        if self.rank == 0:
            print(text, flush=True)

    def var(self, name: str) -> float:
        return float(self.lmp.extract_variable(name))

    def thermo(self) -> None:
        lmp = self.lmp
        step = int(lmp.get_thermo("step"))
        t = lmp.get_thermo("time")
        self.say(f"{step} {t:.10g} {int(lmp.get_natoms())} {self.var('ke_grains'):.10g} {self.var('m_out'):.10g}")

    def run(self, steps: int, pre: bool) -> None:
        self.lmp.command(f"run {int(steps)} pre {'yes' if pre else 'no'} post no")
        if self.rim is not None and self.rim.error is not None:
            raise RuntimeError(f"orifice rim contact failed: {self.rim.error!r}")
        self.thermo()

    def execute(self) -> None:
        p, lmp = self.plan, self.lmp
        lmp.commands_string(self.blocks["setup"])
        wanted = p["n_grains"] * p["n_spheres"]
        if lmp.get_natoms() < wanted:
            self.say(f"WARNING: only {int(lmp.get_natoms()) // p['n_spheres']} of {p['n_grains']} grains could be "
                     "placed without overlap in the insertion region")
        if p["multisphere"]:
            write_rigid_infile(lmp, p, Path(p["files"]["rigid_infile"]), self.rank)
            lmp.commands_string(self.blocks["rigid"])
        lmp.commands_string(self.blocks["measure"])
        self.say("SILOWF_PHASE fill")
        self.run(1, pre=True)
        self.say("SILOWF_PHASE settle")
        chunk = p["chunk_steps"]
        for k in range(p["settle_chunks"]):
            self.run(chunk, pre=(k == 0))
            if self.var("ke_grains") < p["settle_ke_total"] and lmp.get_natoms() > 0:
                break
        t = float(lmp.get_thermo("time"))
        self.say(f"SILOWF_SETTLED time={t!r} ke={self.var('ke_grains')!r}")
        lmp.commands_string(self.blocks["dumps"])
        self.say("SILOWF_PHASE open")
        self.run(1, pre=True)  # writes the first frames (settled bed, plug in place)
        lmp.commands_string(self.blocks["open"])
        self.rim = RimContact(lmp, p["rim"])
        self.rim.attach("rim")
        self.run(max(1, p["open_steps"] - 1), pre=True)
        self.say("SILOWF_PHASE discharge")
        m_prev, stall = 0.0, 0
        for _ in range(p["discharge_chunks"]):
            self.run(chunk, pre=False)
            if lmp.get_natoms() == 0:
                break
            m = self.var("m_out")
            stall = 0 if m > m_prev else stall + 1
            m_prev = m
            if stall >= p["clog_chunks"]:
                self.say(f"SILOWF_STOPPED time={float(lmp.get_thermo('time'))!r}")
                break
        self.say(f"SILOWF_DONE time={float(lmp.get_thermo('time'))!r} atoms={int(lmp.get_natoms())} "
                 f"discharged={self.var('m_out')!r}")


def run_collision(lmp, plan: dict, blocks: dict[str, str], rank: int) -> None:
    """The head-on collision input: setup → [rigid] → measure → run (rim callback if asked)."""
    lmp.commands_string(blocks["setup"])
    if plan["multisphere"]:
        write_rigid_infile(lmp, plan, Path(plan["files"]["rigid_infile"]), rank)
        lmp.commands_string(blocks["rigid"])
    lmp.commands_string(blocks["measure"])
    rim = None
    if plan.get("rim_on"):
        rim = RimContact(lmp, plan["rim"])
        rim.attach("rim")
    lmp.commands_string(blocks["run"])
    if rim is not None and rim.error is not None:
        raise RuntimeError(f"orifice rim contact failed: {rim.error!r}")


def main(argv: list[str]) -> int:
    args = argv[1:]
    collision = bool(args) and args[0] == "--collision"
    if collision:
        args = args[1:]
    if len(args) != 1:
        print("usage: python -m silowf.engines.lammps.child [--collision] RUN_DIR", file=sys.stderr)
        return 2
    run_dir = Path(args[0])
    os.chdir(run_dir)
    from silowf.engines.lammps.runtime import import_lammps
    from silowf.rundir import DECK_NAME, LAMMPS_LOG, LAMMPS_PLAN

    plan = json.loads(Path(LAMMPS_PLAN).read_text())
    blocks = split_blocks(Path(plan.get("input", DECK_NAME)).read_text())
    lammps = import_lammps()
    lmp = lammps.lammps(cmdargs=["-screen", "none", "-log", LAMMPS_LOG, "-nocite"])
    rank = int(lmp.extract_setting("world_rank"))
    run = Run(lmp, plan, blocks, rank)
    try:
        if collision:
            run_collision(lmp, plan, blocks, rank)
        else:
            run.execute()
    except Exception as e:  # LAMMPS errors arrive as exceptions with LAMMPS' own "ERROR: ..." text
        msg = " ".join(str(e).split())
        run.say(msg if msg.startswith("ERROR") else f"ERROR: {type(e).__name__}: {msg}")
        sys.stdout.flush()
        os._exit(1)  # no MPI finalize from a failed rank (it could wait on the others forever)
    lmp.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
