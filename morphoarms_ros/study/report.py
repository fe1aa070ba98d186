"""The study report: Markdown tables laid out like the paper's (per user, then mean ± sd),
CSV and JSON files, and the three figures, written into a folder of the report's own."""
from __future__ import annotations

import csv
import json
from collections import Counter
from pathlib import Path

from morphoarms_ros.session.metrics import COLUMNS as TABLE1_COLUMNS, clock
from morphoarms_ros.study.stats import Summary, summarize
from morphoarms_ros.study.study import Study
from morphoarms_ros.study.sus import adjective, percentile_rank
from morphoarms_ros.study.tables import tlx_tables, ueq_tables

EXPERIENCE = ("arm_experience", "mocap_experience")


def table1_summary(study: Study) -> dict[str, Summary]:
    return {key: summarize([r.metrics[key] for r in study.sessions
                            if r.metrics.get(key) is not None]) for key, _ in TABLE1_COLUMNS}


def _clock_summary(s: Summary) -> str:
    if s.mean is None:
        return "-"
    return clock(s.mean) + ("" if s.sd is None else f" ± {clock(s.sd)}")


def _table(headers: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines


def _num(value: float | None, digits: int = 1) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def markdown(study: Study, figures: dict[str, str]) -> str:
    q = study.questionnaires
    tlx, ueq = tlx_tables(), ueq_tables()
    out = [f"# User study report: {study.folder.name}", "",
           f"{len(study.participants)} participants; {len(study.sessions)} sessions measured. "
           "Written by `morphoarms study report` (rules and sources: docs/study.md).", ""]
    # participants
    if study.people and study.people.participants:
        out += ["## Participants", ""]
        rows = [[p] + [str(study.people.rows[p].get(c) if study.people.rows[p].get(c)
                           is not None else "-") for c in ("age", "sex", *EXPERIENCE)]
                for p in study.people.participants]
        out += _table(["participant", "age", "sex", "robot-arm experience",
                       "mocap experience"], rows)
        ages = summarize([r["age"] for r in study.people.rows.values() if r.get("age")])
        out += ["", f"Age {ages.text()} years; " + "; ".join(
            f"{label}: " + ", ".join(f"{k} {n}" for k, n in sorted(counts.items()))
            for label, counts in _counts(study).items()) + ".", ""]
    # Table I
    out += ["## Table I: task metrics per user", ""]
    headers = ["user"] + [label for _, label in TABLE1_COLUMNS]
    rows = [[r.label] + [str(r.metrics.get(k)) if k == "trials" else clock(r.metrics.get(k))
                         for k, _ in TABLE1_COLUMNS] for r in study.sessions]
    summary = table1_summary(study)
    rows.append(["**mean ± sd**"] + [summary[k].text() if k == "trials"
                                    else _clock_summary(summary[k]) for k, _ in TABLE1_COLUMNS])
    out += _table(headers, rows)
    out += ["", "Times in m:ss; trials are grasp attempts. Definitions: docs/sessions.md.", ""]
    # NASA-TLX
    out += [f"## NASA-TLX (raw, {q.tlx.scale})", ""]
    weighted = bool(q.tlx.weighted)
    headers = ["user"] + [tlx.labels[s] for s in tlx.subscales] + ["raw TLX"] + \
        (["weighted TLX"] if weighted else [])
    rows = []
    for p, ratings in q.tlx.per_participant.items():
        row = [p] + [_num(ratings.get(s), 0) for s in tlx.subscales] + [_num(q.tlx.raw.get(p))]
        rows.append(row + ([_num(q.tlx.weighted.get(p))] if weighted else []))
    rows.append(["**mean ± sd**"] + [q.tlx.subscales[s].text() for s in tlx.subscales]
                + [q.tlx.raw_summary.text()]
                + ([q.tlx.weighted_summary.text()] if weighted else []))
    out += _table(headers, rows)
    out += ["", f"![NASA-TLX]({figures['tlx']})", ""]
    # SUS
    out += ["## SUS", ""]
    rows = [[p, _num(s), percentile_text(percentile_rank(s)), adjective(s)]
            for p, s in q.sus.per_participant.items()]
    rows.append(["**mean ± sd**", q.sus.summary.text(),
                 "-" if q.sus.percentile is None else percentile_text(q.sus.percentile),
                 q.sus.adjective or "-"])
    out += _table(["user", "SUS score", "percentile rank", "adjective"], rows)
    if q.sus.summary.mean is not None:
        out += ["", f"SUS {q.sus.summary.text()}: the {ordinal(q.sus.percentile)} percentile of "
                    "Sauro and Lewis's normative data (mean 68); nearest adjective "
                    f"{q.sus.adjective} (Bangor, Kortum and Miller 2009)."]
    out += ["", f"![SUS]({figures['sus']})", ""]
    # UEQ
    out += ["## UEQ", ""]
    rows = [[p] + [_num(scales.get(s), 2) for s in ueq.scales]
            for p, scales in q.ueq.per_participant.items()]
    rows.append(["**mean ± sd**"] + [q.ueq.scales[s].summary.text(2) for s in ueq.scales])
    out += _table(["user"] + [s.capitalize() for s in ueq.scales], rows)
    out += [""]
    rows = [[s.capitalize(), r.summary.text(2), _num(r.alpha, 2),
             _num(r.alpha_standardized, 2), r.benchmark or "-"]
            for s, r in q.ueq.scales.items()]
    out += _table(["scale", "mean ± sd", "Cronbach's alpha (raw)",
                   "standardised alpha (UEQ tool)", "benchmark"], rows)
    out += ["", "Scale means on -3..+3; benchmark categories of Schrepp, Hinderks and "
                "Thomaschewski (2017), a limit belonging to the category above it. Raw "
                "alpha from the item variances (Cronbach 1951); standardised alpha from the "
                "mean inter-item correlation, as the UEQ handbook describes it.",
            "", f"![UEQ]({figures['ueq']})", ""]
    out += ["## Flags", ""]
    out += [f"- {f.participant}: {f.reason} (reported, not dropped)" for f in q.ueq.flags] \
        or ["None."]
    out += ["", "## Missing, partial or unused data", ""]
    out += [f"- {n}" for n in study.notes] or ["None: every participant has answers, a "
                                               "participants.csv row and measured sessions."]
    return "\n".join(out) + "\n"


def percentile_text(rank: float) -> str:
    """A percentile rank as a whole number, without rounding into 0 or 100."""
    if 99.5 <= rank < 100:
        return ">99"
    if 0 < rank < 0.5:
        return "<1"
    return f"{rank:.0f}"


def ordinal(rank: float) -> str:
    """56 -> '56th', 1 -> '1st', 22 -> '22nd', 13 -> '13th'."""
    n = int(round(rank))
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


def _counts(study: Study) -> dict[str, Counter]:
    labels = {"sex": "sex", "arm_experience": "robot-arm experience",
              "mocap_experience": "mocap experience"}
    return {labels[c]: Counter(str(r[c]) for r in study.people.rows.values()
                               if r.get(c) is not None) for c in labels}


def report_dict(study: Study) -> dict:
    summary = table1_summary(study)
    data = study.questionnaires.to_dict()
    data["table1"] = {"sessions": [{"participant": r.participant, "bag": r.bag,
                                    "source": r.source, **r.metrics} for r in study.sessions],
                      "summary": {k: s.to_dict(3) for k, s in summary.items()}}
    if study.people:
        data["demographics"] = {"rows": study.people.rows,
                                "age": summarize([r["age"] for r in study.people.rows.values()
                                                  if r.get("age")]).to_dict(),
                                "counts": {k: dict(v) for k, v in _counts(study).items()}}
    data["notes"] = study.notes
    return data


def write_csvs(study: Study, out: Path) -> list[Path]:
    q = study.questionnaires
    tlx, ueq = tlx_tables(), ueq_tables()
    table1 = out / "table1.csv"
    with table1.open("w", newline="") as handle:
        w = csv.writer(handle)
        w.writerow(["participant", "bag", "source"] + [k for k, _ in TABLE1_COLUMNS])
        for r in study.sessions:
            w.writerow([r.participant, r.bag, r.source]
                       + ["" if r.metrics.get(k) is None else r.metrics[k]
                          for k, _ in TABLE1_COLUMNS])
    scores = out / "questionnaires.csv"
    flagged = {f.participant for f in q.ueq.flags}
    with scores.open("w", newline="") as handle:
        w = csv.writer(handle)
        w.writerow(["participant", "sus"] + [f"tlx_{s}" for s in tlx.subscales]
                   + ["tlx_raw", "tlx_weighted"] + [f"ueq_{s}" for s in ueq.scales]
                   + ["ueq_flagged"])
        for p in q.participants:
            ratings = q.tlx.per_participant.get(p, {})
            scales = q.ueq.per_participant.get(p, {})
            w.writerow([p, _cell(q.sus.per_participant.get(p))]
                       + [_cell(ratings.get(s)) for s in tlx.subscales]
                       + [_cell(q.tlx.raw.get(p)), _cell(q.tlx.weighted.get(p))]
                       + [_cell(scales.get(s)) for s in ueq.scales] + [int(p in flagged)])
    summary = out / "summary.csv"
    with summary.open("w", newline="") as handle:
        w = csv.writer(handle)
        w.writerow(["measure", "mean", "sd", "n", "interpretation"])
        for k, s in table1_summary(study).items():
            w.writerow([f"table1_{k}", _cell(s.mean), _cell(s.sd), s.n, ""])
        for s in tlx.subscales:
            v = q.tlx.subscales[s]
            w.writerow([f"tlx_{s}", _cell(v.mean), _cell(v.sd), v.n, f"scale {q.tlx.scale}"])
        v = q.tlx.raw_summary
        w.writerow(["tlx_raw", _cell(v.mean), _cell(v.sd), v.n, f"scale {q.tlx.scale}"])
        if q.tlx.weighted_summary:
            v = q.tlx.weighted_summary
            w.writerow(["tlx_weighted", _cell(v.mean), _cell(v.sd), v.n, f"scale {q.tlx.scale}"])
        v = q.sus.summary
        w.writerow(["sus", _cell(v.mean), _cell(v.sd), v.n,
                    "" if v.mean is None else f"percentile {q.sus.percentile:.1f}; "
                                              f"{q.sus.adjective}"])
        for s, r in q.ueq.scales.items():
            w.writerow([f"ueq_{s}", _cell(r.summary.mean), _cell(r.summary.sd), r.summary.n,
                        f"{r.benchmark or ''}; alpha {_cell(r.alpha)}; standardised alpha "
                        f"{_cell(r.alpha_standardized)}"])
    return [table1, scores, summary]


def _cell(value: float | None) -> str | float:
    return "" if value is None else round(value, 3)


def write_report(study: Study, out: str | Path) -> list[Path]:
    """Write report.md, report.json, the CSVs and figures/ into ``out`` (a folder the caller
    made sure may be written: morphoarms_ros.outputs.own_folder); returns the files."""
    from morphoarms_ros.study.figures import draw_all

    out = Path(out)
    figures = draw_all(study.questionnaires, out / "figures")
    md = out / "report.md"
    md.write_text(markdown(study, {k: str(p.relative_to(out)) for k, p in figures.items()}))
    js = out / "report.json"
    js.write_text(json.dumps(report_dict(study), indent=2) + "\n")
    return [md, js, *write_csvs(study, out), *figures.values()]
