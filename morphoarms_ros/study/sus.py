"""System Usability Scale: the score (Brooke 1996), its percentile rank in the Sauro and
Lewis normative data and the nearest adjective of Bangor, Kortum and Miller (2009)."""
from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass
from typing import Mapping, Sequence

from morphoarms_ros.study.stats import Summary, exact, summarize
from morphoarms_ros.study.tables import sus_tables


def sus_score(answers: Sequence[int]) -> float:
    """0..100 from the ten answers (1..5) in the standard order: odd items x - 1, even
    items 5 - x, the sum times 2.5."""
    t = sus_tables()
    if len(answers) != t.items:
        raise ValueError(f"SUS has {t.items} items, not {len(answers)}")
    total = 0
    for number, x in enumerate(answers, start=1):
        if not t.answer_range[0] <= x <= t.answer_range[1]:
            raise ValueError(f"SUS item {number}: {x} is out of range 1..5")
        total += (x - 1) if number in t.positive_items else (5 - x)
    return total * t.factor


def percentile_rank(score) -> float:
    """Percentile rank (%) of a SUS score in Sauro and Lewis's table, linear between rows
    (computed exactly; a float score is taken as the decimal it prints as)."""
    table = [(exact(s), exact(p)) for s, p in sus_tables().percentiles]
    score = exact(score)
    scores = [s for s, _ in table]
    if not scores[0] <= score <= scores[-1]:
        raise ValueError(f"a SUS score is 0..100, not {float(score)}")
    i = bisect_right(scores, score) - 1
    if i >= len(table) - 1:
        return float(table[-1][1])
    (s0, p0), (s1, p1) = table[i], table[i + 1]
    return float(p0 + (p1 - p0) * (score - s0) / (s1 - s0))


def adjective(score) -> str:
    """The adjective whose mean SUS score (Bangor et al. 2009, Table 3) is nearest. The
    bands meet at the midpoints between two means and a midpoint belongs to the upper
    adjective ("Good from 61.15"); compared exactly (a float score is taken as the
    decimal it prints as, so pass ``Summary.exact`` for a mean)."""
    score = exact(score)
    ranked = sorted(sus_tables().adjectives, key=lambda a: exact(a[1]))
    best = ranked[0]
    for candidate in ranked[1:]:
        # ascending order: a tie (a midpoint) goes to the later, upper adjective
        if abs(exact(candidate[1]) - score) <= abs(exact(best[1]) - score):
            best = candidate
    return best[0]


@dataclass(frozen=True)
class SusResult:
    per_participant: dict[str, float]
    summary: Summary
    skipped: list[str]          # participants with a blank answer (allow_missing)

    @property
    def percentile(self) -> float | None:
        return None if self.summary.exact is None else percentile_rank(self.summary.exact)

    @property
    def adjective(self) -> str | None:
        return None if self.summary.exact is None else adjective(self.summary.exact)

    def to_dict(self) -> dict:
        pct = self.percentile
        return {"mean": self.summary.to_dict()["mean"], "sd": self.summary.to_dict()["sd"],
                "n": self.summary.n,
                "percentile": None if pct is None else round(pct, 1),
                "adjective": self.adjective,
                "per_participant": {p: {"score": s, "percentile": round(percentile_rank(s), 1),
                                        "adjective": adjective(s)}
                                    for p, s in self.per_participant.items()}}


def score_sus(answers: Mapping[str, Sequence[int | None]]) -> SusResult:
    """Per participant scores (a participant with a blank answer is skipped and listed),
    their mean and sd; the percentile and adjective are of the mean score."""
    scores, skipped = {}, []
    for participant, values in answers.items():
        if any(v is None for v in values):
            skipped.append(participant)
            continue
        scores[participant] = sus_score(values)
    return SusResult(scores, summarize([exact(v) for v in scores.values()]), skipped)
