"""OpenMP threads of the reference engine wait passively by default, and a user's OMP_WAIT_POLICY is kept.

libgomp's default spins up to ~20 ms at every barrier; on a shared host a 2-thread step then costs ~30x
the CPU of a passive wait (issue #23).  The policy is read once, when the OpenMP runtime loads, so it is
checked in a fresh interpreter that imports silowf.reference first.
"""

import os
import subprocess
import sys

import pytest

PROBE = (
    "import os, silowf.reference as r; r.set_threads(2); "
    "print(os.environ['OMP_WAIT_POLICY'])"
)


def _policy(**env_extra) -> str:
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    env.update(env_extra)
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True)
    return out.stdout.strip()


def test_default_wait_policy_is_passive():
    assert _policy() == "passive"


@pytest.mark.parametrize("user", ["active", "PASSIVE"])
def test_user_wait_policy_is_kept(user):
    assert _policy(OMP_WAIT_POLICY=user) == user
