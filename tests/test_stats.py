"""silowf.stats: the Student-t quantile that replaces scipy.stats.t in the campaign trend test."""

from __future__ import annotations

import math

import pytest

from silowf.stats import betainc, t

# NIST/SEMATECH e-Handbook of Statistical Methods, section 1.3.6.7.2 "Critical Values of the Student's t
# Distribution" (https://www.itl.nist.gov/div898/handbook/eda/section3/eda3672.htm), printed to 3 decimals:
# upper-tail probability 0.05 / 0.025 / 0.005, i.e. q = 0.95 / 0.975 / 0.995.
NIST = {
    1: (6.314, 12.706, 63.657), 2: (2.920, 4.303, 9.925), 3: (2.353, 3.182, 5.841), 4: (2.132, 2.776, 4.604),
    5: (2.015, 2.571, 4.032), 6: (1.943, 2.447, 3.707), 7: (1.895, 2.365, 3.499), 8: (1.860, 2.306, 3.355),
    9: (1.833, 2.262, 3.250), 10: (1.812, 2.228, 3.169), 20: (1.725, 2.086, 2.845), 30: (1.697, 2.042, 2.750),
    100: (1.660, 1.984, 2.626),
}


@pytest.mark.parametrize("df", sorted(NIST))
def test_quantiles_match_the_nist_table(df):
    for q, want in zip((0.95, 0.975, 0.995), NIST[df]):
        assert t.ppf(q, df) == pytest.approx(want, abs=5e-4), (df, q)


@pytest.mark.parametrize("q", [0.5 + 1e-9, 0.6, 0.9, 0.975, 0.999, 1 - 1e-6])
def test_closed_forms_for_one_and_two_degrees_of_freedom(q):
    # df = 1 is the Cauchy distribution; df = 2 has t = (2q - 1) / sqrt(2 q (1 - q))
    assert t.ppf(q, 1) == pytest.approx(math.tan(math.pi * (q - 0.5)), rel=1e-10)
    assert t.ppf(q, 2) == pytest.approx((2 * q - 1) / math.sqrt(2 * q * (1 - q)), rel=1e-10)


def test_large_df_tends_to_the_normal_quantile_and_the_cdf_inverts_the_quantile():
    assert t.ppf(0.975, 10**7) == pytest.approx(1.959963985, abs=1e-6)  # z_0.975 of the normal distribution
    for df in (1, 3, 7.5, 40):
        for q in (0.01, 0.3, 0.5, 0.8, 0.975):
            assert t.cdf(t.ppf(q, df), df) == pytest.approx(q, abs=1e-12)
    assert t.ppf(0.025, 5) == -t.ppf(0.975, 5)
    assert abs(t.ppf(0.5, 5)) < 1e-12


def test_incomplete_beta_special_cases_and_bad_arguments():
    assert betainc(1.0, 1.0, 0.3) == pytest.approx(0.3, rel=1e-14)          # uniform
    assert betainc(2.0, 1.0, 0.3) == pytest.approx(0.09, rel=1e-13)         # x^a for b = 1
    assert betainc(2.5, 4.0, 0.4) == pytest.approx(1 - betainc(4.0, 2.5, 0.6), rel=1e-13)  # symmetry
    for bad in ((0.0, 1.0, 0.5), (1.0, 1.0, 1.5)):
        with pytest.raises(ValueError):
            betainc(*bad)
    with pytest.raises(ValueError, match="degrees of freedom"):
        t.ppf(0.975, 0)
    with pytest.raises(ValueError, match="probability"):
        t.ppf(1.5, 3)
