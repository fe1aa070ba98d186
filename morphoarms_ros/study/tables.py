"""The published tables, loaded from ``data/*.yaml`` (the numbers live there, each with its
source): SUS percentiles and adjectives, the UEQ items and benchmark, the TLX subscales."""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

DATA = Path(__file__).resolve().parent / "data"


def _load(name: str) -> dict:
    from morphoarms_ros.config import safe_load_yaml

    return safe_load_yaml((DATA / name).read_text())


@dataclass(frozen=True)
class SusTables:
    items: int
    answer_range: tuple[int, int]
    positive_items: frozenset[int]
    factor: float
    normative_mean: float
    percentiles: tuple[tuple[float, float], ...]   # (raw score, percentile rank %)
    adjectives: tuple[tuple[str, float], ...]      # (adjective, mean SUS of that adjective)


@dataclass(frozen=True)
class UeqItem:
    number: int
    left: str
    right: str
    scale: str
    positive_left: bool


@dataclass(frozen=True)
class UeqTables:
    answer_range: tuple[int, int]
    items: tuple[UeqItem, ...]
    scales: tuple[str, ...]
    categories: tuple[str, ...]
    benchmark: dict[str, tuple[float, ...]]  # scale -> lower limits, best category first
    max_spread: int
    scales_to_flag: int
    max_identical_answers: int

    def scale_items(self, scale: str) -> tuple[UeqItem, ...]:
        return tuple(item for item in self.items if item.scale == scale)


@dataclass(frozen=True)
class TlxTables:
    subscales: tuple[str, ...]
    labels: dict[str, str]
    answer_range: tuple[int, int]
    to_100_factor: float

    @property
    def pairs(self) -> tuple[tuple[str, str], ...]:
        """The 15 pairwise comparisons, in subscale order."""
        s = self.subscales
        return tuple((s[i], s[j]) for i in range(len(s)) for j in range(i + 1, len(s)))


@lru_cache(maxsize=None)
def sus_tables() -> SusTables:
    d = _load("sus.yaml")
    return SusTables(d["items"], tuple(d["answer_range"]), frozenset(d["positive_items"]),
                     float(d["factor"]), float(d["normative_mean"]),
                     tuple((float(s), float(p)) for s, p in d["percentiles"]),
                     tuple((str(a), float(m)) for a, m in d["adjectives"]))


@lru_cache(maxsize=None)
def ueq_tables() -> UeqTables:
    d = _load("ueq.yaml")
    items = tuple(UeqItem(i, left, right, scale, side == "left")
                  for i, (left, right, scale, side) in enumerate(d["items"], start=1))
    rules = d["inconsistency"]
    return UeqTables(tuple(d["answer_range"]), items, tuple(d["scales"]),
                     tuple(d["benchmark_categories"]),
                     {k: tuple(float(x) for x in v) for k, v in d["benchmark"].items()},
                     int(rules["max_spread"]), int(rules["scales_to_flag"]),
                     int(rules["max_identical_answers"]))


@lru_cache(maxsize=None)
def tlx_tables() -> TlxTables:
    d = _load("tlx.yaml")
    return TlxTables(tuple(d["subscales"]), dict(d["labels"]), tuple(d["answer_range"]),
                     float(d["to_100_factor"]))
