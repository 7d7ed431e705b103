"""Parse speed of silowf's dump reader vs a plain line-by-line Python parser, and HDF5 re-read.

    python benchmarks/parse_speed.py [--mb 200] [--atoms 100000] [--keep DIR] [--real DUMP ...]
                                     [--real-runs DIR]

Writes a synthetic LIGGGHTS-style ``dump custom`` (trailing space after each field, 14 columns,
%g values like the engine) of about ``--mb`` MB, then measures, on the same file:

* ``silowf``: :func:`silowf.io.iter_dump_frames` (all frames, all columns, validated), once per row
  parser engine (``native``, the default, ``pandas``, and ``pyarrow`` if installed: ``silowf.io.dump_rows``);
  ``native/frame`` is the native parser called frame by frame from Python (the reader before
  :mod:`silowf.io.dump_batch`, which reads the regular frames many per C++ call);
* ``python``: a straightforward reader (``for line in f: line.split()`` + ``float``);
* ``convert``: :func:`silowf.io.convert_dumps` (parse + HDF5 write);
* ``reread``: :func:`silowf.io.read_trajectory` of the result (all datasets into memory).

``--real DUMP ...`` also times every engine on real engine dumps (default: the LIGGGHTS dumps of
``tests/data/liggghts``): many small frames, other value widths.  ``--real-runs DIR`` times the dumps of a
LIGGGHTS run (``ci-rods``) and a LAMMPS run (``ci-spheres --engine lammps``) in ``DIR``, made there with
``silowf run`` first when missing (minutes; needs both engines).

Prints MB/s of dump text, wall and per CPU-second (the CPU time of the process, threads included: on a
shared host the wall rate depends on the load, printed with the CPU model), and the ratios.  The
line-by-line parser is timed on a prefix of the file (``--python-mb``, default 40 MB) and reported as MB/s,
because it is slow.
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import silowf.io.dump_batch as dump_batch  # noqa: E402
from silowf.io import DumpReader, convert_dumps, iter_dump_frames, read_trajectory  # noqa: E402
from silowf.errors import DumpFormatError  # noqa: E402
from silowf.io.dump_rows import ENGINES, check_engine  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
REAL = sorted((ROOT / "tests" / "data" / "liggghts").glob("*/dumps/*.dump"))
#: --real-runs: (run directory name, scene, extra ``silowf run`` arguments)
REAL_RUNS = [("liggghts-ci-rods", "campaigns/scenes/ci-rods.yaml", []),
             ("lammps-ci-spheres", "campaigns/scenes/ci-spheres.yaml", ["--engine", "lammps"])]
#: the native parser frame by frame from Python (dump_batch off): the reader before the batches
PER_FRAME = "native/frame"


def engines() -> list[str]:
    """The row parsers installed here, and the native one frame by frame."""
    out = []
    for e in ENGINES:
        try:
            check_engine(e, "engine")
            out.append(e)
        except DumpFormatError:  # pyarrow without the arrow extra
            pass
    return out[:1] + [PER_FRAME] + out[1:]


def read_all(path: Path, engine: str) -> int:
    n = 0
    batch = dump_batch.BATCH_BYTES
    dump_batch.BATCH_BYTES = 0 if engine == PER_FRAME else batch
    try:
        with DumpReader(path, engine="native" if engine == PER_FRAME else engine) as rd:
            for fr in rd.frames():
                n += fr.n
    finally:
        dump_batch.BATCH_BYTES = batch
    return n


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def real_run_dumps(top: Path) -> list[Path]:
    """The dumps of the --real-runs runs in ``top`` (each run made first when missing)."""
    out = []
    for name, scene, extra in REAL_RUNS:
        run = top / name
        if not (run / "summary.json").exists():
            print(f"making {run} (silowf run {scene} {' '.join(extra)}) ...", flush=True)
            subprocess.run([sys.executable, "-m", "silowf", "run", str(ROOT / scene), *extra, "-o", str(run)],
                           check=True, stdout=subprocess.DEVNULL)
        out += sorted((run / "dumps").glob("*.dump"))
    return out


def time_real(paths: list[Path], repeat: int) -> None:
    for real in paths:
        rmb = real.stat().st_size / 1e6
        with open(real, "rb") as f:
            frames = f.read().count(b"ITEM: TIMESTEP")
        rates = []
        for eng in engines():
            t_e, _ = best(lambda eng=eng, real=real: read_all(real, eng), repeat)
            rates.append(f"{eng} {rmb / t_e:.0f} / {rmb / max(CPU['last'], 1e-9):.0f}")
        print(f"  real {real.parent.parent.name}/{real.name} ({rmb:.2f} MB, {frames} frames), MB/s wall / "
              f"per CPU-s: " + ", ".join(rates))

NAMES = ["id", "mol", "type", "x", "y", "z", "vx", "vy", "vz", "omegax", "omegay", "omegaz",
         "radius", "mass"]


def make_dump(path: Path, mb: float, atoms: int, seed: int = 0, leave: float = 0.0) -> int:
    """``leave``: fraction of the grains that have left by the last frame (a discharge: the
    rows of later frames are fewer; the HDF5 marks them absent)."""
    rng = np.random.default_rng(seed)
    all_ids = np.arange(1, atoms + 1)
    # number of frames so that the file is about ``mb`` MB (rows are ~115 bytes)
    rows_total = mb * 1e6 / 115.0
    nfr = max(1, int(round(rows_total / (atoms * (1.0 - leave / 2.0)))))
    with open(path, "wb") as f:
        step = 0
        nf = 0
        while f.tell() < mb * 1e6:
            n = max(1, int(round(atoms * (1.0 - leave * min(1.0, nf / max(1, nfr - 1))))))
            ids = np.sort(rng.permutation(all_ids)[:n]) if n < atoms else all_ids
            pos = rng.uniform(-0.07, 0.07, (n, 3))
            pos[:, 2] += 0.4
            vel = rng.normal(0, 0.05, (n, 3))
            om = rng.normal(0, 5.0, (n, 3))
            f.write(b"ITEM: TIMESTEP\n%d\nITEM: NUMBER OF ATOMS\n%d\n" % (step, n))
            f.write(b"ITEM: BOX BOUNDS ff ff ff\n-0.08 0.08\n-0.08 0.08\n-0.03 0.9\n")
            f.write(("ITEM: ATOMS " + " ".join(NAMES) + " \n").encode())
            cols = [ids, ids, np.ones(n, int)] + [pos[:, k] for k in range(3)] + \
                   [vel[:, k] for k in range(3)] + [om[:, k] for k in range(3)] + \
                   [np.full(n, 0.0012), np.full(n, 8.10682e-06)]
            block = np.column_stack(cols)
            np.savetxt(f, block, fmt="%d %d %d" + " %g" * 11 + " ")
            step += 1000
            nf += 1
    return nf


def python_parser(path: Path, limit_bytes: int) -> tuple[int, int]:
    """Plain line-by-line reader: returns (frames, bytes read)."""
    frames = 0
    nbytes = 0
    with open(path, "rb") as f:
        while nbytes < limit_bytes:
            line = f.readline()
            if not line:
                break
            nbytes += len(line)
            if line.startswith(b"ITEM: TIMESTEP"):
                s = f.readline()
                nbytes += len(s)
                f.readline()
                s = f.readline()
                nbytes += 22 + len(s)
                n = int(s)
                for _ in range(4):
                    nbytes += len(f.readline())
                names = f.readline().split()[2:]
                nbytes += 12 + 3 * len(names)
                rows = []
                for _ in range(n):
                    ln = f.readline()
                    nbytes += len(ln)
                    rows.append([float(x) for x in ln.split()])
                arr = np.array(rows)
                _ = {k: arr[:, i] for i, k in enumerate(names)}
                frames += 1
    return frames, nbytes


CPU = {}


def best(fn, repeat: int):
    """Best wall time of ``repeat`` calls (the best CPU seconds of them stored in ``CPU["last"]``: on a
    shared host the two minima need not come from the same call)."""
    out = None
    times = []
    for _ in range(repeat):
        c = time.process_time()
        t = time.perf_counter()
        out = fn()
        times.append((time.perf_counter() - t, time.process_time() - c))
    CPU["last"] = min(cpu for _, cpu in times)
    return min(wall for wall, _ in times), out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--mb", type=float, default=200.0)
    ap.add_argument("--atoms", type=int, default=100_000)
    ap.add_argument("--python-mb", type=float, default=40.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--leave", type=float, default=0.0,
                    help="fraction of grains gone by the last frame (0 = all present)")
    ap.add_argument("--keep", type=Path, default=None, help="work directory to keep")
    ap.add_argument("--real", type=Path, nargs="*", default=None,
                    help="real engine dumps to time too (default: tests/data/liggghts/*/dumps/*.dump)")
    ap.add_argument("--real-runs", type=Path, default=None,
                    help="directory of a LIGGGHTS and a LAMMPS run whose dumps to time (made when missing)")
    a = ap.parse_args(argv)
    work = Path(a.keep) if a.keep else Path(tempfile.mkdtemp(prefix="silowf-bench-"))
    work.mkdir(parents=True, exist_ok=True)
    try:
        dump = work / f"grains_leave{a.leave:g}.dump"
        if not dump.exists():
            t = time.perf_counter()
            nf = make_dump(dump, a.mb, a.atoms, leave=a.leave)
            print(f"wrote {dump} ({nf} frames) in {time.perf_counter() - t:.1f} s")
        size = dump.stat().st_size
        mb = size / 1e6
        print(f"file: {mb:.1f} MB, {a.atoms} atoms in frame 0, {a.leave:.0%} gone by the last "
              f"frame; {cpu_model()}, cpus={os.cpu_count()}, load average {os.getloadavg()[0]:.1f}")
        # warm the page cache and pyarrow
        with open(dump, "rb") as f:
            while f.read(1 << 24):
                pass
        next(iter(iter_dump_frames(dump)))  # import / thread-pool warm-up

        def ours():
            n = 0
            for fr in iter_dump_frames(dump):
                n += fr.n
            return n

        t_ours, nrows = best(ours, a.repeat)
        r_ours = mb / t_ours
        c_ours = CPU["last"]
        print(f"silowf iter_dump_frames : {t_ours:7.3f} s  {r_ours:8.1f} MB/s  ({nrows} rows; "
              f"{c_ours:.2f} CPU-s = {mb / c_ours:.0f} MB per CPU-s)")
        for eng in engines():
            t_e, _ = best(lambda eng=eng: read_all(dump, eng), a.repeat)
            print(f"  engine {eng:8s}        : {t_e:7.3f} s  {mb / t_e:8.1f} MB/s  "
                  f"({CPU['last']:.2f} CPU-s = {mb / CPU['last']:.0f} MB per CPU-s)")
        time_real(a.real if a.real is not None else REAL, a.repeat)
        if a.real_runs is not None:
            time_real(real_run_dumps(a.real_runs), a.repeat)

        lim = int(min(size, a.python_mb * 1e6))
        t_py, (pf, pbytes) = best(lambda: python_parser(dump, lim), 1)
        r_py = pbytes / 1e6 / t_py
        c_py = CPU["last"]
        print(f"python line-by-line     : {t_py:7.3f} s  {r_py:8.1f} MB/s  "
              f"(on the first {pbytes / 1e6:.0f} MB, {pf} frames; {pbytes / 1e6 / c_py:.0f} MB per CPU-s)")
        print(f"speed-up vs python      : {r_ours / r_py:8.1f} x")

        h5 = work / f"trajectory_leave{a.leave:g}.h5"
        t_conv, _ = best(lambda: convert_dumps([dump], h5), 1)
        print(f"convert_dumps (-> HDF5) : {t_conv:7.3f} s  {mb / t_conv:8.1f} MB/s  "
              f"(HDF5 {h5.stat().st_size / 1e6:.1f} MB)")
        t_read, tr = best(lambda: read_trajectory(h5), a.repeat)
        print(f"read_trajectory (HDF5)  : {t_read:7.3f} s  "
              f"({tr.n_frames} frames x {tr.n_grains} grains; {CPU['last']:.2f} CPU-s)")
        print(f"HDF5 re-read vs text parse: {t_ours / t_read:6.1f} x faster (wall), "
              f"{c_ours / max(CPU['last'], 1e-9):.1f} x (CPU)")
        print(f"load average now: {os.getloadavg()[0]:.1f}")
    finally:
        if a.keep is None:
            shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
