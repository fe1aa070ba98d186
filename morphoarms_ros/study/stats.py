"""Descriptive statistics the questionnaires share: mean, sample sd, Cronbach's alpha
(raw and standardised).

Values that are compared with a published limit (a UEQ benchmark limit, a SUS adjective
midpoint) are kept exact: answers are integers, so a scale value or a SUS score is a
Fraction, and so is their mean (``Summary.exact``); the limits are read as the decimals
they are printed as (``exact``). A float sum would put 1.52 a hair below 1.52."""
from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from numbers import Rational
from typing import Sequence


def exact(value) -> Fraction:
    """A number as an exact Fraction; a float as the decimal it prints as (1.52 -> 38/25),
    which is how a published table gives its limits."""
    if isinstance(value, Rational):
        return Fraction(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"{value} has no exact value")
        return Fraction(repr(value))
    return Fraction(str(value))


@dataclass(frozen=True)
class Summary:
    """Mean and sample standard deviation (n - 1) of ``n`` values; None where undefined
    (no values; a single value has no sd)."""
    mean: float | None
    sd: float | None
    n: int
    #: the mean as an exact Fraction when every value was exact (ints or Fractions)
    exact: Fraction | None = None

    def to_dict(self, digits: int = 2) -> dict:
        return {"mean": _round(self.mean, digits), "sd": _round(self.sd, digits), "n": self.n}

    def text(self, digits: int = 1) -> str:
        """'mean ± sd' as the paper writes it ('-' when there is nothing to summarise)."""
        if self.mean is None:
            return "-"
        if self.sd is None:
            return f"{self.mean:.{digits}f}"
        return f"{self.mean:.{digits}f} ± {self.sd:.{digits}f}"


def _round(value: float | None, digits: int) -> float | None:
    return None if value is None else round(value, digits)


def summarize(values: Sequence[float]) -> Summary:
    """Mean and sample sd; the mean also exact (``Summary.exact``) when every value is an
    int or a Fraction, so that it can be compared with a published limit."""
    values = list(values)
    n = len(values)
    if not n:
        return Summary(None, None, 0)
    mean_exact = None
    if all(isinstance(v, Rational) for v in values):
        mean_exact = sum((Fraction(v) for v in values), Fraction(0)) / n
        mean = float(mean_exact)
    else:
        mean = math.fsum(float(v) for v in values) / n
    if n < 2:
        return Summary(mean, None, n, mean_exact)
    if mean_exact is not None:
        var = sum(((Fraction(v) - mean_exact) ** 2 for v in values), Fraction(0)) / (n - 1)
        return Summary(mean, math.sqrt(var), n, mean_exact)
    floats = [float(v) for v in values]
    return Summary(mean, math.sqrt(sum((v - mean) ** 2 for v in floats) / (n - 1)), n)


def variance(values: Sequence[float]):
    """Sample variance (n - 1); exact (a Fraction) for ints or Fractions."""
    if all(isinstance(v, Rational) for v in values):
        values = [Fraction(v) for v in values]
    mean = sum(values) / len(values)
    return sum((v - mean) ** 2 for v in values) / (len(values) - 1)


def cronbach_alpha(rows: Sequence[Sequence[float]]) -> float | None:
    """Cronbach's (raw) alpha of a scale: rows are respondents, columns the scale's items.
    alpha = k / (k - 1) * (1 - sum of item variances / variance of the row sums)
    (Cronbach 1951). None when it is undefined: fewer than two respondents or items, or
    every respondent giving the same total (zero total variance)."""
    if len(rows) < 2 or len(rows[0]) < 2:
        return None
    k = len(rows[0])
    item_variance = sum(variance([row[i] for row in rows]) for i in range(k))
    total_variance = variance([sum(row) for row in rows])
    if total_variance == 0:
        return None
    return float(k / (k - 1) * (1 - item_variance / total_variance))


def mean_inter_item_correlation(rows: Sequence[Sequence[float]]) -> float | None:
    """The mean Pearson correlation over every pair of a scale's items (rows are
    respondents). None when a pair's correlation is undefined (an item everybody answered
    alike) or there are fewer than two respondents or items."""
    if len(rows) < 2 or len(rows[0]) < 2:
        return None
    k = len(rows[0])
    columns = [[Fraction(row[i]) for row in rows] for i in range(k)]
    correlations = []
    for i in range(k):
        for j in range(i + 1, k):
            a, b = columns[i], columns[j]
            ma, mb = sum(a) / len(a), sum(b) / len(b)
            cov = sum((x - ma) * (y - mb) for x, y in zip(a, b))
            va = sum((x - ma) ** 2 for x in a)
            vb = sum((y - mb) ** 2 for y in b)
            if va == 0 or vb == 0:
                return None
            correlations.append(float(cov) / math.sqrt(float(va) * float(vb)))
    return math.fsum(correlations) / len(correlations)


def standardized_alpha(rows: Sequence[Sequence[float]]) -> float | None:
    """The standardised alpha, from the mean inter-item correlation r:
    k r / (1 + (k - 1) r), the form the UEQ handbook describes and the UEQ data analysis
    tool reports. It equals the raw alpha when every item has the same variance; None
    where it is undefined (see ``mean_inter_item_correlation``)."""
    r = mean_inter_item_correlation(rows)
    if r is None:
        return None
    k = len(rows[0])
    denominator = 1 + (k - 1) * r
    if denominator == 0:
        return None
    return k * r / denominator
