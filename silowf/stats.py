"""Student's t distribution without SciPy: the CDF and its quantile (for 95 % confidence intervals).

``t.ppf(q, df)`` is used as ``scipy.stats.t.ppf`` was (``silowf.campaign.trend``): the value below which a
Student-t variable with ``df`` degrees of freedom falls with probability ``q``.

The CDF is written with the regularised incomplete beta function,
``P(T <= x) = 1 - I_{df/(df+x²)}(df/2, 1/2) / 2 = 1/2 + I_{x²/(df+x²)}(1/2, df/2) / 2`` for ``x >= 0``
(Abramowitz & Stegun 26.7.1 with 26.5.27; the second form where ``x² < df``, the first elsewhere),
evaluated by its continued fraction (A&S 26.5.8) with the modified Lentz method; the quantile is found by
bisection on that CDF to ``1e-12`` relative. Checked against the closed forms for df = 1 and 2 and the
tabulated critical values of the NIST/SEMATECH e-Handbook (tests/test_stats.py).
"""

from __future__ import annotations

import math

_EPS = 1e-15
_TINY = 1e-300


def _betacf(a: float, b: float, x: float) -> float:
    """Continued fraction of the incomplete beta function (A&S 26.5.8), modified Lentz method."""
    c, d = 1.0, 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / (d if abs(d) > _TINY else _TINY)
    h = d
    for m in range(1, 10_000):
        m2 = 2 * m
        for num in (m * (b - m) * x / ((a + m2 - 1.0) * (a + m2)),
                    -(a + m) * (a + b + m) * x / ((a + m2) * (a + m2 + 1.0))):
            d = 1.0 + num * d
            d = 1.0 / (d if abs(d) > _TINY else _TINY)
            c = 1.0 + num / c
            c = c if abs(c) > _TINY else _TINY
            h *= d * c
        if abs(d * c - 1.0) < _EPS:
            return h
    raise ArithmeticError(f"incomplete beta continued fraction did not converge (a={a}, b={b}, x={x})")


def betainc(a: float, b: float, x: float) -> float:
    """Regularised incomplete beta function ``I_x(a, b)`` for ``a, b > 0`` and ``0 <= x <= 1``."""
    if not (a > 0 and b > 0 and 0.0 <= x <= 1.0):
        raise ValueError(f"betainc: need a, b > 0 and 0 <= x <= 1 (got a={a}, b={b}, x={x})")
    if x in (0.0, 1.0):
        return x
    ln_front = (math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x))
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(ln_front) * _betacf(a, b, x) / a
    return 1.0 - math.exp(ln_front) * _betacf(b, a, 1.0 - x) / b


class StudentT:
    """Student's t distribution: :meth:`cdf` and its inverse :meth:`ppf` (``df`` > 0, any real)."""

    @staticmethod
    def cdf(x: float, df: float) -> float:
        if not df > 0:
            raise ValueError(f"Student t: degrees of freedom must be > 0 (got {df})")
        x2 = x * x
        if x2 < df:  # near the centre: I_{x²/(df+x²)}(1/2, df/2) keeps its relative precision
            half = 0.5 * betainc(0.5, 0.5 * df, x2 / (df + x2))
            return 0.5 + half if x >= 0 else 0.5 - half
        tail = 0.5 * betainc(0.5 * df, 0.5, df / (df + x2))
        return 1.0 - tail if x >= 0 else tail

    @classmethod
    def ppf(cls, q: float, df: float) -> float:
        """The quantile: ``x`` with ``cdf(x, df) = q`` for ``0 < q < 1`` (±inf at 0 and 1)."""
        if not 0.0 <= q <= 1.0:
            raise ValueError(f"Student t: probability must be within 0–1 (got {q})")
        if q in (0.0, 1.0):
            return math.copysign(math.inf, q - 0.5)
        if q < 0.5:
            return -cls.ppf(1.0 - q, df)
        lo, hi = 0.0, 1.0
        while cls.cdf(hi, df) < q:
            lo, hi = hi, 2.0 * hi
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if cls.cdf(mid, df) < q:
                lo = mid
            else:
                hi = mid
            if hi - lo <= 1e-12 * hi:
                break
        return 0.5 * (lo + hi)


#: ``t.ppf(0.975, n - 1)``: the two-sided 95 % Student-t factor, as with ``scipy.stats.t``.
t = StudentT()
