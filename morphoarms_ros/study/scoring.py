"""All three questionnaires of an answer sheet, and the JSON ``morphoarms study score``
writes: sus, tlx, tlx_overall, ueq, flags and what was missing."""
from __future__ import annotations

from dataclasses import dataclass

from morphoarms_ros.study.answers import AnswerSheet, sus_columns, tlx_columns, ueq_columns
from morphoarms_ros.study.sus import SusResult, score_sus
from morphoarms_ros.study.tlx import TlxResult, score_tlx
from morphoarms_ros.study.ueq import UeqResult, score_ueq


@dataclass(frozen=True)
class Questionnaires:
    participants: list[str]
    sus: SusResult
    tlx: TlxResult
    ueq: UeqResult
    missing: list[str]          # one sentence per blank cell or absent column

    def flags(self) -> list[dict]:
        return [f.to_dict() for f in self.ueq.flags]

    def to_dict(self) -> dict:
        return {"participants": self.participants, "sus": self.sus.to_dict(),
                "tlx": self.tlx.to_dict(), "tlx_overall": self.tlx.overall_dict(),
                "ueq": self.ueq.to_dict(),
                "ueq_per_participant": {p: {s: round(v, 2) for s, v in scales.items()}
                                        for p, scales in self.ueq.per_participant.items()},
                "flags": self.flags(), "missing": self.missing}


def score_sheet(sheet: AnswerSheet, scale_100: bool = False,
                ueq_suspicious_at: int | None = None) -> Questionnaires:
    pairs = {p: c for p, c in sheet.pairs.items()} if sheet.has_pairs else None
    return Questionnaires(
        list(sheet.participants),
        score_sus(sheet.answers(sus_columns())),
        score_tlx(sheet.answers(tlx_columns()), pairs, scale_100),
        score_ueq(sheet.answers(ueq_columns()), ueq_suspicious_at),
        [p.sentence() for p in sheet.missing])


def alpha_text(r) -> str:
    """A UEQ scale's Cronbach's alpha: the raw one, and the standardised one (the UEQ
    tool's) beside it where the two differ at two decimals."""
    def two(v):
        return "-" if v is None else f"{v:.2f}"

    if not r.alphas_differ:
        return f"alpha {two(r.alpha)}"
    return f"alpha {two(r.alpha)} (standardised {two(r.alpha_standardized)})"


def summary_lines(q: Questionnaires) -> list[str]:
    """The scores as a few lines for the terminal."""
    from morphoarms_ros.study.tables import tlx_tables

    lines = [f"{len(q.participants)} participants"]
    pct = q.sus.percentile
    lines.append(f"SUS {q.sus.summary.text()}"
                 + (f", percentile {pct:.0f} (Sauro & Lewis), {q.sus.adjective} (Bangor et al.)"
                    if pct is not None else ""))
    labels = tlx_tables().labels
    tlx = ", ".join(f"{labels[s]} {v.text()}" for s, v in q.tlx.subscales.items())
    lines.append(f"NASA-TLX ({q.tlx.scale}): {tlx}; raw TLX {q.tlx.raw_summary.text()}"
                 + (f"; weighted TLX {q.tlx.weighted_summary.text()}"
                    if q.tlx.weighted_summary else ""))
    for scale, r in q.ueq.scales.items():
        lines.append(f"UEQ {scale}: {r.summary.text(2)}, {alpha_text(r)}, "
                     f"{r.benchmark or '-'}")
    for flag in q.ueq.flags:
        lines.append(f"flag: {flag.participant} (UEQ): {flag.reason}")
    for sentence in q.missing:
        lines.append(f"missing: {sentence}")
    return lines
