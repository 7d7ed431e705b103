import numpy as np
import pytest

from silowf.reference import params_from_paper, set_threads

D = 2.4e-3
RHO = 1120.0


@pytest.fixture(autouse=True)
def _one_thread():
    set_threads(1)
    yield
    set_threads(2)


@pytest.fixture
def rod():
    """Paper parameters, L/d = 3."""
    return params_from_paper(D, 3 * D, RHO)


@pytest.fixture
def sphere():
    return params_from_paper(D, D, RHO)


def rot(axis, angle):
    """Rotation matrix about a unit axis."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
