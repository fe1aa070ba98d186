"""User Experience Questionnaire: answers 1..7 transformed to -3..+3 with each item's
polarity, the six scale means, Cronbach's alpha, the benchmark category of Schrepp,
Hinderks and Thomaschewski (2017) and the handbook's inconsistency heuristics."""
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Mapping, Sequence

from morphoarms_ros.study.stats import (Summary, cronbach_alpha, exact, standardized_alpha,
                                        summarize)
from morphoarms_ros.study.tables import ueq_tables


def transform(answers: Sequence[int | None]) -> list[int | None]:
    """The 26 answers (1..7, left term to right term) as -3..+3, +3 the positive end."""
    t = ueq_tables()
    if len(answers) != len(t.items):
        raise ValueError(f"UEQ has {len(t.items)} items, not {len(answers)}")
    out = []
    for item, x in zip(t.items, answers):
        if x is None:
            out.append(None)
        elif not t.answer_range[0] <= x <= t.answer_range[1]:
            raise ValueError(f"UEQ item {item.number}: {x} is out of range 1..7")
        else:
            out.append(4 - x if item.positive_left else x - 4)
    return out


def benchmark_category(scale: str, mean) -> str:
    """excellent, good, above average, below average or bad for a scale mean. A lower limit
    belongs to its category (1.52 is "good" for attractiveness), compared exactly: pass the
    mean as a Fraction (``Summary.exact``); a float is taken as the decimal it prints as."""
    t = ueq_tables()
    value = exact(mean)
    for category, lower in zip(t.categories, t.benchmark[scale]):
        if value >= exact(lower):
            return category
    return t.categories[-1]


@dataclass(frozen=True)
class UeqFlag:
    participant: str
    reason: str
    inconsistent_scales: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        return {"participant": self.participant, "instrument": "ueq", "reason": self.reason,
                "inconsistent_scales": list(self.inconsistent_scales)}


def inconsistency_flags(participant: str, transformed: Sequence[int | None],
                        suspicious_at: int | None = None) -> list[UeqFlag]:
    """The handbook's heuristics for one participant: their best and worst item of a scale
    more than 3 apart in ``suspicious_at`` or more scales (default: the data file's
    ``scales_to_flag``, 3, as the UEQ data analysis tool marks a response); more than 15
    identical answers. A scale with a blank item (--allow-missing) is not judged: it is
    left out of the participant's scores, so it is left out of the heuristic too.
    Reported, never used to drop anyone."""
    t = ueq_tables()
    threshold = t.scales_to_flag if suspicious_at is None else suspicious_at
    flags = []
    spread_scales = []
    for scale in t.scales:
        values = [transformed[i.number - 1] for i in t.scale_items(scale)]
        if any(v is None for v in values):
            continue
        if max(values) - min(values) > t.max_spread:
            spread_scales.append(scale)
    if len(spread_scales) >= threshold:
        flags.append(UeqFlag(participant, f"best and worst answer differ by more than "
                                          f"{t.max_spread} in {len(spread_scales)} scales "
                                          f"({', '.join(spread_scales)})", tuple(spread_scales)))
    raw = [v for v in transformed if v is not None]
    # identical answer categories: compare the raw positions, i.e. undo the polarity
    positions = [(-v if item.positive_left else v) for item, v in zip(t.items, transformed)
                 if v is not None]
    most = max((positions.count(v) for v in set(positions)), default=0)
    if raw and most > t.max_identical_answers:
        flags.append(UeqFlag(participant, f"{most} of {len(positions)} answers are the same "
                                          f"answer category (more than "
                                          f"{t.max_identical_answers})"))
    return flags


@dataclass(frozen=True)
class ScaleResult:
    summary: Summary
    alpha: float | None                 # Cronbach's raw alpha (item variances)
    benchmark: str | None
    #: the standardised alpha (mean inter-item correlation), which the UEQ tool reports
    alpha_standardized: float | None = None

    @property
    def alphas_differ(self) -> bool:
        """Whether the two alphas differ at the two decimals they are shown with."""
        return _two(self.alpha) != _two(self.alpha_standardized)

    def to_dict(self) -> dict:
        s = self.summary.to_dict()
        return {"mean": s["mean"], "sd": s["sd"], "n": s["n"],
                "alpha": _two(self.alpha), "alpha_standardized": _two(self.alpha_standardized),
                "benchmark": self.benchmark}


def _two(value: float | None) -> float | None:
    return None if value is None else round(value, 2)


@dataclass(frozen=True)
class UeqResult:
    scales: dict[str, ScaleResult]
    per_participant: dict[str, dict[str, float]]   # participant -> scale -> mean
    flags: list[UeqFlag]
    skipped: dict[str, list[str]]                  # scale -> participants with a blank

    def to_dict(self) -> dict:
        return {scale: r.to_dict() for scale, r in self.scales.items()}


def score_ueq(answers: Mapping[str, Sequence[int | None]],
              suspicious_at: int | None = None) -> UeqResult:
    """Scale means per participant (a scale with a blank item is left out for that
    participant), mean and sd over participants, both alphas over the participants who
    answered every item of the scale, the benchmark category of the exact mean, and the
    flags (``suspicious_at``: see ``inconsistency_flags``)."""
    t = ueq_tables()
    transformed = {p: transform(values) for p, values in answers.items()}
    per = {p: {} for p in transformed}
    exact_values: dict[str, list[Fraction]] = {s: [] for s in t.scales}
    skipped = {s: [] for s in t.scales}
    scales = {}
    for scale in t.scales:
        numbers = [i.number - 1 for i in t.scale_items(scale)]
        rows = []
        for participant, values in transformed.items():
            row = [values[n] for n in numbers]
            if any(v is None for v in row):
                skipped[scale].append(participant)
                continue
            rows.append(row)
            value = Fraction(sum(row), len(row))
            exact_values[scale].append(value)
            per[participant][scale] = float(value)
        summary = summarize(exact_values[scale])
        scales[scale] = ScaleResult(summary, cronbach_alpha(rows),
                                    None if summary.exact is None
                                    else benchmark_category(scale, summary.exact),
                                    standardized_alpha(rows))
    flags = [f for p, values in transformed.items()
             for f in inconsistency_flags(p, values, suspicious_at)]
    return UeqResult(scales, per, flags, skipped)
