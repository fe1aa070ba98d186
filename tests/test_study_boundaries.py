"""Study numbers exactly on a published limit (issue 21, item 6): every UEQ benchmark limit
and every SUS adjective midpoint is reached by real answer sets, and the value on the limit
takes the category above it, the value one answer below takes the one below. Float sums
put several of these into the lower category."""
from __future__ import annotations

import json
import subprocess
import sys
from fractions import Fraction

import pytest

from morphoarms_ros.study.stats import cronbach_alpha, exact, standardized_alpha, summarize
from morphoarms_ros.study.sus import adjective, score_sus
from morphoarms_ros.study.tables import sus_tables, ueq_tables
from morphoarms_ros.study.ueq import inconsistency_flags, score_ueq, transform


def _spread(total: int, n: int, low: int, high: int) -> list[int]:
    """n integers in [low, high] summing to ``total``, as even as possible."""
    assert low * n <= total <= high * n
    base, extra = divmod(total - low * n, n)
    return [low + base + (1 if i < extra else 0) for i in range(n)]


def _ueq_answers(scale: str, transformed_total: int) -> list[int]:
    """A 26-answer set, neutral outside ``scale``, whose transformed answers on ``scale``
    add up to ``transformed_total``."""
    t = ueq_tables()
    items = t.scale_items(scale)
    answers = [4] * 26
    for item, value in zip(items, _spread(transformed_total, len(items), -3, 3)):
        answers[item.number - 1] = 4 - value if item.positive_left else value + 4
    assert sum(transform(answers)[i.number - 1] for i in items) == transformed_total
    return answers


def _ueq_study(scale: str, mean: Fraction, n: int = 100) -> dict[str, list[int]]:
    k = len(ueq_tables().scale_items(scale))
    total = mean * k * n
    assert total.denominator == 1
    per_participant = _spread(int(total), n, -3 * k, 3 * k)
    return {f"P{i:03d}": _ueq_answers(scale, t) for i, t in enumerate(per_participant)}


LIMITS = [(scale, i, limit) for scale, limits in ueq_tables().benchmark.items()
          for i, limit in enumerate(limits)]


@pytest.mark.parametrize("scale, index, limit", LIMITS,
                         ids=[f"{s}-{lim}" for s, _, lim in LIMITS])
def test_a_ueq_mean_exactly_on_a_benchmark_limit_takes_the_category_above(scale, index, limit):
    t = ueq_tables()
    on = score_ueq(_ueq_study(scale, exact(limit))).scales[scale]
    assert on.summary.exact == exact(limit)
    assert f"{on.summary.mean:.2f}" == f"{limit:.2f}"
    assert on.benchmark == t.categories[index], (scale, limit)
    # one answer step lower over the 100 participants: just below the limit
    k = len(t.scale_items(scale))
    below = score_ueq(_ueq_study(scale, exact(limit) - Fraction(1, k * 100))).scales[scale]
    assert below.summary.exact < exact(limit)
    assert below.benchmark == t.categories[index + 1], (scale, limit)


def _midpoints() -> list[tuple[str, str, Fraction]]:
    ranked = sorted(sus_tables().adjectives, key=lambda a: exact(a[1]))
    return [(lo[0], hi[0], (exact(lo[1]) + exact(hi[1])) / 2)
            for lo, hi in zip(ranked, ranked[1:])]


def _sus_answers(units: int) -> list[int]:
    """Ten SUS answers whose item scores (0..4 each) add up to ``units`` (score / 2.5)."""
    scores = _spread(units, 10, 0, 4)
    return [s + 1 if number % 2 else 5 - s for number, s in enumerate(scores, start=1)]


@pytest.mark.parametrize("lower, upper, midpoint", _midpoints(),
                         ids=[f"{float(m)}" for _, _, m in _midpoints()])
def test_a_sus_mean_exactly_on_an_adjective_midpoint_takes_the_upper_adjective(
        lower, upper, midpoint):
    n = 50                                     # 50 x every midpoint is a multiple of 2.5
    units = midpoint * n / Fraction(5, 2)
    assert units.denominator == 1
    on = score_sus({f"P{i}": _sus_answers(u)
                    for i, u in enumerate(_spread(int(units), n, 0, 40))})
    assert on.summary.exact == midpoint
    assert on.adjective == upper
    below = score_sus({f"P{i}": _sus_answers(u)
                       for i, u in enumerate(_spread(int(units) - 1, n, 0, 40))})
    assert below.adjective == lower
    assert adjective(midpoint) == upper and adjective(midpoint - Fraction(1, 1000)) == lower


def test_docs_good_from_61_15():
    assert adjective(61.15) == "Good" and adjective(61.14) == "OK"


def test_the_mean_of_exact_values_is_exact():
    values = [Fraction(3, 2), Fraction(1, 3), 1]
    s = summarize(values)
    assert s.exact == Fraction(17, 18) and s.mean == pytest.approx(17 / 18)
    assert summarize([0.1, 0.2]).exact is None          # floats stay floats


# ------------------------------------------------------------ inconsistency flag
def _with_spread(scales: list[str]) -> list[int]:
    t = ueq_tables()
    values = [5 if not item.positive_left else 3 for item in t.items]     # +1 everywhere
    for scale in scales:
        first, second = t.scale_items(scale)[:2]
        values[first.number - 1] = 7 if first.positive_left else 1        # -3
        values[second.number - 1] = 1 if second.positive_left else 7      # +3
    return values


def test_a_scale_with_a_blank_item_is_not_judged_for_the_inconsistency_flag():
    t = ueq_tables()
    answers = _with_spread(["novelty", "efficiency", "stimulation"])
    assert [f.inconsistent_scales for f in inconsistency_flags("P", transform(answers))] \
        == [("efficiency", "stimulation", "novelty")]
    # blank the third item of stimulation: the spread of the other items is still 6, but
    # the scale is not scored for P, so it is not judged either; two scales do not flag
    answers[t.scale_items("stimulation")[2].number - 1] = None
    assert not [f for f in inconsistency_flags("P", transform(answers))
                if f.inconsistent_scales]
    result = score_ueq({"P": answers})
    assert "stimulation" not in result.per_participant["P"]
    assert not [f for f in result.flags if f.inconsistent_scales]


def test_the_suspicious_threshold_is_explicit_and_defaults_to_three():
    assert ueq_tables().scales_to_flag == 3
    two = transform(_with_spread(["novelty", "efficiency"]))
    assert not [f for f in inconsistency_flags("P", two) if f.inconsistent_scales]
    assert [f.inconsistent_scales for f in inconsistency_flags("P", two, suspicious_at=2)] \
        == [("efficiency", "novelty")]
    three = transform(_with_spread(["novelty", "efficiency", "stimulation"]))
    assert not [f for f in inconsistency_flags("P", three, suspicious_at=4)
                if f.inconsistent_scales]


# ------------------------------------------------------------ both alphas
def test_raw_and_standardised_alpha_by_hand():
    # items [1, 2, 3] (var 1) and [2, 3, 3] (var 1/3): raw alpha 6/7; their correlation
    # r = 1 / sqrt(2 * 2/3) = sqrt(3)/2, standardised alpha 2r / (1 + r)
    rows = [[1, 2], [2, 3], [3, 3]]
    r = 3 ** 0.5 / 2
    assert cronbach_alpha(rows) == pytest.approx(6 / 7)
    assert standardized_alpha(rows) == pytest.approx(2 * r / (1 + r))
    # equal item variances: the two are the same (2/3 here)
    same = [[1, 1], [2, 3], [3, 2]]
    assert cronbach_alpha(same) == pytest.approx(2 / 3)
    assert standardized_alpha(same) == pytest.approx(2 / 3)
    assert standardized_alpha([[1, 1], [1, 2]]) is None       # an item with no variance


def test_score_json_and_terminal_show_both_alphas_where_they_differ(tmp_path):
    from morphoarms_ros.study.answers import answer_columns

    t = ueq_tables()
    rows = []
    for i, shift in enumerate([0, 1, 2, 3, 1, 2]):
        ueq = [min(7, max(1, 4 + ((n * 3 + i * 5 + shift) % 7) - 3)) for n in range(26)]
        rows.append([f"P{i}"] + [10] * 6 + [3] * 10 + ueq)
    csv = tmp_path / "answers.csv"
    csv.write_text(",".join(answer_columns()) + "\n"
                   + "".join(",".join(map(str, r)) + "\n" for r in rows))
    out = tmp_path / "scores.json"
    run = subprocess.run([sys.executable, "-m", "morphoarms_ros", "study", "score",
                          str(csv), "--json", str(out)], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stderr
    data = json.loads(out.read_text())
    differing = [s for s in t.scales
                 if data["ueq"][s]["alpha"] != data["ueq"][s]["alpha_standardized"]]
    assert differing, data["ueq"]
    for s in differing:
        assert f"(standardised {data['ueq'][s]['alpha_standardized']:.2f})" in run.stdout
