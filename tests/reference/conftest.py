"""Fixtures of the reference-engine tests: one thread, the paper's rod and sphere parameters."""

import pytest

from refhelp import D, RHO
from silowf.reference import params_from_paper, set_threads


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
