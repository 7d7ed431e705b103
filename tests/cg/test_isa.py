"""Kernel paths of the native core (AVX-512, AVX2, baseline x86-64): the one taken is reported
(cg._core.isa()), each one the CPU supports can be forced (cg._core.set_isa, SILOWF_CG_ISA), and they agree to
round-off on small problems through every deposition kernel (Cartesian density fast path with a periodic wrap,
general point path with gradients, kinetic stress, segments; (r, z) points, segments and the ring method)."""
import os
import subprocess
import sys

import numpy as np
import pytest

import cg
from cg import _core
from oracle import random_system

PATHS = _core.supported_isas()
KEYS = ("density", "packing_fraction", "momentum", "orientation", "kinetic_stress", "contact_stress")


@pytest.fixture
def restore_isa():
    prev = _core.isa()
    yield
    _core.set_isa(prev)


def test_path_reported_and_forced(restore_isa):
    assert _core.isa() in ("avx512", "avx2", "baseline")
    assert PATHS[0] == _core.best_isa() and PATHS[-1] == "baseline"
    for p in PATHS:
        assert _core.set_isa(p) == p
        assert _core.isa() == p
    assert _core.set_isa("auto") == _core.best_isa()
    with pytest.raises(ValueError):
        _core.set_isa("sse9")
    for p in {"avx512", "avx2"} - set(PATHS):
        with pytest.raises(ValueError):
            _core.set_isa(p)


def _isa_in_subprocess(value):
    env = dict(os.environ, SILOWF_CG_ISA=value)
    r = subprocess.run([sys.executable, "-c", "from cg import _core; print(_core.isa())"], env=env,
                       capture_output=True, text=True, check=True)
    return r.stdout.strip(), r.stderr


def test_environment_forces_path():
    assert _isa_in_subprocess("baseline") == ("baseline", "")
    path, err = _isa_in_subprocess("bogus")  # refused with a warning: the best path
    assert path == _core.best_isa() and "SILOWF_CG_ISA" in err


def _system(rng, n=40, nc=30):
    pos, vel, m, vol, ori, i, j, f, cp = random_system(rng, n, nc, box=0.8)
    pos[0, :2] = 0.0  # on the axis
    pos[1, :2] = [0.03, -0.02]  # near it
    return (pos, vel, m, vol, ori), cg.Contacts(i, j, f, cp)


def _close(a, b, what):
    err = np.abs(a - b).max() / max(np.abs(b).max(), 1e-300)
    assert err < 1e-13, f"{what}: max difference {err:.2e} of the max"


def _all_paths(fn):
    """fn() with every supported path forced; the results of each against the baseline's."""
    prev = _core.isa()
    try:
        out = {}
        for p in PATHS:
            _core.set_isa(p)
            out[p] = fn()
    finally:
        _core.set_isa(prev)
    return out


@pytest.mark.parametrize("name", ["gaussian", "shifted_gaussian", "lucy"])
@pytest.mark.parametrize("grid", ["xyz", "xyz-periodic", "rz"])
def test_paths_agree_to_round_off(name, grid):
    rng = np.random.default_rng(11)
    args, contacts = _system(rng)
    k = cg.Kernel(name, 0.15, 4.0)
    if grid == "rz":
        g = cg.AxisymmetricGrid(1.5, -1.4, 1.4, (20, 40))
        opts = [{}, {"contact_path": "grain"}] + ([{"rz_contact_method": "ring"}] if name == "gaussian" else [])
    else:
        g = cg.CartesianGrid((-1.0,) * 3, (1.0,) * 3, (16, 16, 16), periodic=(grid == "xyz-periodic",) * 3)
        opts = [{}, {"gradient": "analytic"}, {"contact_path": "grain"}]
    for o in opts:
        res = _all_paths(lambda o=o: cg.CoarseGraining(g, k, nthreads=2, **o).compute(*args, contacts=contacts))
        for p in PATHS[:-1]:
            for key in KEYS:
                _close(getattr(res[p], key), getattr(res["baseline"], key), f"{p} vs baseline, {o}, {key}")


def test_density_fast_path_agrees():
    """One quantity, Gaussian kernel: the Cartesian density path (padded lanes, a periodic z window that wraps)."""
    rng = np.random.default_rng(12)
    n = 16
    h = 1.0 / n
    pos = np.concatenate([rng.random((200, 3)), [[0.01, 0.5, 0.99], [0.999, 0.001, 0.5], [0.5, 0.5, 0.999]]])
    q = rng.uniform(0.5, 2.0, (len(pos), 1))

    def run():
        out = np.zeros(n ** 3)
        _core.deposit_points_cart((0.0,) * 3, (h,) * 3, (n,) * 3, (True,) * 3, 0, h, 4 * h, pos, q, out, None, 2)
        return out

    def general():  # two quantities: the general point path
        out = np.zeros((n ** 3, 2))
        _core.deposit_points_cart((0.0,) * 3, (h,) * 3, (n,) * 3, (True,) * 3, 0, h, 4 * h, pos,
                                  np.ascontiguousarray(np.repeat(q, 2, axis=1)), out, None, 2)
        return out[:, 0]

    res = _all_paths(run)
    ref = _all_paths(general)
    for p in PATHS:
        _close(res[p], ref[p], f"{p}: density path vs general path")
        _close(res[p], res["baseline"], f"{p} vs baseline")
