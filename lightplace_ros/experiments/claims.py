"""The paper's claims (section VI), each checked in every regime with a stated rule.

A claim is reproduced in a regime when the ranking it states holds on the paper's statistic
*and* the paired 95 % bootstrap interval (``comparisons.compare``) against the nearest competitor
excludes zero; otherwise it is not reproduced there. Over regimes the verdict is "reproduced"
(every regime), "not reproduced" (none) or "regime-dependent". Rules per claim:

- FG beats GP: factor graph over residual GP (model study).
- Logprob 1.07 gives the lowest RMSE: Logprob 1.07 over the best other trigger arm.
- Every 10 is the best Every n: Every 10 over the better of Every 5 and Every 20.
- First and Last Step are worst: the worst other trigger arm over the better of the two.
- Logprob re-configures mostly early: share of Logprob 1.07's re-configurations in steps 1-50,
  interval over runs above 50 %.
- System gains: proposed over baseline per level, interval above zero (the paper's number is
  quoted; whether it lies in the interval is said).
"""
from __future__ import annotations

import numpy as np

from lightplace_ros.experiments.studies import LEVELS, Arm, Panel
from lightplace_ros.experiments.comparisons import (EARLY_STEPS, METRICS, PAPER_IMPROVEMENT,
                                                    Comparison, arm_rows, compare, early_share,
                                                    find_arm)


def _verdict(ok: bool) -> str:
    return "reproduced" if ok else "not reproduced"


def _significant(c: Comparison) -> bool:
    return np.isfinite(c.low) and c.low > 0


def _best(arms: list[Arm], panel, rows, column, reference: Arm, worst=False) -> Arm | None:
    """The arm with the lowest (``worst``: highest) paper-statistic RMSE relative to
    ``reference`` among ``arms``."""
    scored = [(compare(a, reference, panel, rows, column).estimate, a) for a in arms]
    scored = [(s, a) for s, a in scored if np.isfinite(s)]
    if not scored:
        return None
    return (min if worst else max)(scored, key=lambda item: item[0])[1]


def _ranking(claimed: Arm, competitor: Arm | None, panel, rows, column):
    """(claimed over competitor, reproduced?) for "claimed beats every competitor"."""
    if claimed is None or competitor is None:
        return None, False
    c = compare(claimed, competitor, panel, rows, column)
    return c, _significant(c)


def claim_rows(arms: list[Arm], panel: Panel, rows: dict, regime: str) -> list[tuple]:
    """(claim, metric, finding, verdict) for one regime."""
    def arm(study, label):
        return find_arm(arms, study, label, regime)

    triggers = [a for a in arms if a.study == "trigger" and a.regime == regime]
    out = []
    for column, metric in METRICS.items():
        fg, gp = arm("model", "factor graph"), arm("model", "residual GP")
        c, ok = _ranking(fg, gp, panel, rows, column)
        if c:
            out.append(("FG beats GP", metric, f"FG over GP {c.text()}", _verdict(ok)))
        logprob = arm("trigger", "Logprob 1.07")
        if logprob:
            others = [a for a in triggers if a is not logprob]
            rival = _best(others, panel, rows, column, logprob)
            c, ok = _ranking(logprob, rival, panel, rows, column)
            if c:
                out.append(("Logprob 1.07 gives the lowest RMSE", metric,
                            f"over the best other arm ({rival.label}) {c.text()}", _verdict(ok)))
        every = {n: arm("trigger", f"Every {n}") for n in (5, 10, 20)}
        if all(every.values()):
            rival = _best([every[5], every[20]], panel, rows, column, every[10])
            c, ok = _ranking(every[10], rival, panel, rows, column)
            out.append(("Every 10 is the best Every n", metric,
                        f"over {rival.label} {c.text()}", _verdict(ok)))
        first, last = arm("trigger", "First Step"), arm("trigger", "Last Step")
        if first and last:
            middle = [a for a in triggers if a not in (first, last)]
            better_end = _best([first, last], panel, rows, column, first)
            worst_middle = _best(middle, panel, rows, column, better_end, worst=True)
            c, ok = _ranking(worst_middle, better_end, panel, rows, column)
            if c:
                out.append(("First and Last Step are worst", metric,
                            f"worst other arm ({worst_middle.label}) over {better_end.label} "
                            f"{c.text()}", _verdict(ok)))
        for level in LEVELS:
            p, b = arm("system", f"{level}/proposed"), arm("system", f"{level}/baseline")
            c, ok = _ranking(p, b, panel, rows, column)
            if c:
                inside = "inside" if c.low <= PAPER_IMPROVEMENT[level] <= c.high else "outside"
                out.append((f"system gain at level {level} (paper +{PAPER_IMPROVEMENT[level]} %)",
                            metric, f"proposed over baseline {c.text()}; paper's value {inside} "
                            "the interval", _verdict(ok)))
    logprob = arm("trigger", "Logprob 1.07")
    if logprob and arm_rows(logprob, panel, rows):
        share, low, high = early_share(arm_rows(logprob, panel, rows))
        counts = [r["n_placements"] - 1 for r in arm_rows(logprob, panel, rows)]
        out.append(("Logprob re-configures mostly early", f"share in steps 1-{EARLY_STEPS}",
                    f"{100 * share:.0f} % [{100 * low:.0f}, {100 * high:.0f}] of "
                    f"{np.median(counts):g} (median) re-configurations per mission",
                    _verdict(np.isfinite(low) and low > 0.5)))
    return out


def claims_table(arms: list[Arm], panel: Panel, rows: dict) -> list[str]:
    """The claims table per regime, then one verdict per claim over all regimes."""
    regimes = list(dict.fromkeys(a.regime for a in arms))
    lines = ["| claim | regime | metric | our finding (paper statistic [95 % CI]) | verdict |",
             "|---|---|---|---|---|"]
    overall: dict[tuple, list[str]] = {}
    for regime in regimes:
        for claim, metric, finding, verdict in claim_rows(arms, panel, rows, regime):
            lines.append(f"| {claim} | {regime} | {metric} | {finding} | {verdict} |")
            overall.setdefault((claim, metric), []).append(verdict)
    lines += ["", "| claim | metric | verdict over the regimes |", "|---|---|---|"]
    for (claim, metric), verdicts in overall.items():
        combined = (verdicts[0] if len(set(verdicts)) == 1 else "regime-dependent")
        lines.append(f"| {claim} | {metric} | {combined} |")
    return lines
