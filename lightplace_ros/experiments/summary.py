"""The markdown summary of the studies beside the paper's: per regime the reference points, each
study's arms and comparisons (``comparisons.py``: the paper's statistic with a paired bootstrap
interval), then the paper's claims (``claims.py``).
"""
from __future__ import annotations

import os
import platform
from datetime import datetime, timedelta
from pathlib import Path

import numpy as np

from lightplace_ros.core.light.scenario import regimes
from lightplace_ros.experiments.claims import claims_table
from lightplace_ros.experiments.comparisons import (BOOTSTRAP_SAMPLES, METRICS, arm_rows, compare,
                                                    early_share, find_arm)
from lightplace_ros.experiments.studies import LEVELS, Arm, Panel

#: pairs (better, reference) reported per level of the system study
COMPARISONS = (("proposed", "baseline"), ("improved", "baseline"), ("improved", "proposed"))


def cumulative_placements(rows: list[dict], steps: int) -> np.ndarray:
    """Mean over runs of the number of re-configurations up to each step 1..steps."""
    if not rows:
        return np.zeros(steps)
    counts = np.zeros((len(rows), steps))
    for i, row in enumerate(rows):
        for step in row["placement_steps"]:
            if 1 <= step <= steps:
                counts[i, step - 1] += 1
    return np.cumsum(counts, axis=1).mean(axis=0)


def _num(value, spec: str = ".1f") -> str:
    return "-" if value is None or not np.isfinite(value) else format(value, spec)


def _median(got, column) -> float:
    return float(np.median([r[column] for r in got])) if got else float("nan")


# --- tables ------------------------------------------------------------------------------------

ARM_HEADER = ("| arm | median final RMSE (IQR) | median mean-over-steps RMSE | median gap closed | "
              "median regret | re-configurations (median, mean) | share in steps 1-50 | "
              "mean wall (s) |\n|---|---|---|---|---|---|---|---|")


def arm_line(arm: Arm, panel: Panel, rows: dict) -> str:
    got = arm_rows(arm, panel, rows)
    if not got:
        return f"| {arm.label} | - | - | - | - | - | - | - |"
    final = [r["final_rmse"] for r in got]
    q1, q3 = np.percentile(final, [25, 75])
    recon = [r["n_placements"] - 1 for r in got]
    share = early_share(got)[0]
    return (f"| {arm.label} | {np.median(final):.1f} ({q1:.1f} - {q3:.1f}) | "
            f"{_median(got, 'mean_rmse'):.1f} | {100 * _median(got, 'gap_closed'):.1f} % | "
            f"{100 * _median(got, 'regret'):.1f} % | {np.median(recon):g}, {np.mean(recon):.1f} | "
            f"{_num(100 * share, '.0f')} % | {np.mean([r['wall_seconds'] for r in got]):.1f} |")


def reference_table(arms: list[Arm], panel: Panel, rows: dict, regime: str) -> list[str]:
    """Per level and environment: all off, floor, oracle and the share of cells L^u > L^d."""
    seen = {}
    for arm in arms:
        if arm.regime == regime:
            for r in arm_rows(arm, panel, rows):
                seen.setdefault((r["settings"].level, r["settings"].env_seed), r)
    lines = ["| level | env | all lights off | floor | oracle | oracle gap to floor | "
             "cells with L^u > L^d |", "|---|---|---|---|---|---|---|"]
    for (level, env), r in sorted(seen.items()):
        lines.append(f"| {level} | {env} | {r['all_off']:.1f} | {r['floor']:.1f} | "
                     f"{r['oracle']:.1f} | {r['oracle'] - r['floor']:.1f} | "
                     f"{100 * r['unknown_above_desired']:.1f} % |")
    runs = list({r["key"]: r for a in arms if a.regime == regime
                 for r in arm_rows(a, panel, rows)}.values())
    if runs:
        below = [r for r in runs if r["final_rmse"] < r["oracle"]]
        lines += ["", f"The oracle is the best placement our search found, not the optimum: "
                  f"{len(below)} of {len(runs)} runs end below it (largest gap closed "
                  f"{100 * max(r['gap_closed'] for r in runs):.1f} %, lowest regret "
                  f"{100 * min(r['regret'] for r in runs):.1f} %)."]
    return lines


def comparison_table(pairs: list[tuple[str, Arm, Arm]], panel: Panel, rows: dict) -> list[str]:
    lines = ["| comparison | " + " | ".join(f"{label}: paper statistic [95 % CI]"
                                           for label in METRICS.values()) + " |",
             "|---|" + "---|" * len(METRICS)]
    for title, better, reference in pairs:
        cells = [compare(better, reference, panel, rows, column).text() for column in METRICS]
        lines.append(f"| {title} | " + " | ".join(cells) + " |")
    return lines


def study_comparisons(arms: list[Arm], study: str, regime: str) -> list[tuple[str, Arm, Arm]]:
    """The comparisons reported under a study's table."""
    mine = [a for a in arms if a.study == study and a.regime == regime]
    if study == "model":
        fg, gp = (find_arm(arms, "model", label, regime) for label in ("factor graph", "residual GP"))
        return [("factor graph over residual GP", fg, gp)] if fg and gp else []
    if study == "trigger":
        every10 = find_arm(arms, "trigger", "Every 10", regime)
        return [(f"{a.label} over Every 10", a, every10) for a in mine if a is not every10]
    out = []
    for level in LEVELS:
        for better, reference in COMPARISONS:
            b = find_arm(arms, "system", f"{level}/{better}", regime)
            r = find_arm(arms, "system", f"{level}/{reference}", regime)
            if b and r:
                out.append((f"{level}: {better} over {reference}", b, r))
    return out


STUDY_TITLES = {"model": "Model study (level A, Every 10, improved placer)",
                "trigger": "Trigger study (level A, factor graph, improved placer)",
                "system": "System study (levels A, B, C)"}


def markdown(arms: list[Arm], panel: Panel, rows: dict, figures: dict[str, str]) -> str:
    """The summary: per regime the reference points and every study, then the paper's claims."""
    lines = ["# lightplace experiments (paper section VI)", "",
             f"Panel: env seeds 1..{panel.envs} x run seeds 0..{panel.seeds - 1}, "
             f"{panel.steps} steps per mission. RMSE is the RMSE of the true light against the "
             "desired map over free cells. Gap closed = (all off - x) / (all off - oracle); "
             "regret = (x - oracle) / oracle. Comparisons: the paper's statistic (median over "
             "environments of the per-environment improvement of the medians over seeds) with a "
             f"paired 95 % bootstrap interval over (env, seed) pairs ({BOOTSTRAP_SAMPLES} "
             "resamples). Paper systems use the paper's Nelder-Mead placer.", "",
             _timing_line(arms, panel, rows), "", f"Machine: {machine()}.", ""]
    known = regimes()
    for regime in dict.fromkeys(a.regime for a in arms):
        overrides = ", ".join(f"{k} {v}" for k, v in known.get(regime, {}).items()) or "the levels' values"
        lines += [f"## Regime `{regime}` ({overrides})", "", "### Reference points", ""]
        lines += reference_table(arms, panel, rows, regime) + [""]
        for study in ("model", "trigger", "system"):
            study_arms = [a for a in arms if a.study == study and a.regime == regime]
            if not study_arms:
                continue
            done = sum(len(arm_rows(a, panel, rows)) for a in study_arms)
            lines += [f"### {STUDY_TITLES[study]}", "",
                      f"{done} of {len(study_arms) * panel.envs * panel.seeds} runs finished.", "",
                      ARM_HEADER] + [arm_line(a, panel, rows) for a in study_arms] + [""]
            lines += comparison_table(study_comparisons(arms, study, regime), panel, rows) + [""]
            for name in (f"{regime}_{study}_rmse", f"{regime}_{study}_cumulative",
                         f"{regime}_{study}_operator_cost", f"{regime}_{study}_improvement"):
                if name in figures:
                    lines += [f"![{name}]({figures[name]})", ""]
    lines += ["## Paper claims", ""] + claims_table(arms, panel, rows) + [""]
    return "\n".join(lines)


def machine() -> str:
    """CPU model, core count, OS and Python of this machine."""
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            model = next(line.split(":", 1)[1].strip() for line in fh if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return (f"{model}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}")


def _timing_line(arms, panel, rows) -> str:
    """Compute and elapsed time of the distinct finished runs of these arms."""
    got = {r["key"]: r for a in arms for r in arm_rows(a, panel, rows)}.values()
    if not got:
        return "No finished runs yet."
    stamps = sorted(datetime.fromisoformat(r["finished_at"]) for r in got)
    compute = sum(r["wall_seconds"] for r in got)
    first = min(datetime.fromisoformat(r["finished_at"]) - timedelta(seconds=r["wall_seconds"])
                for r in got)
    return (f"{len(got)} distinct missions finished; mission compute {compute / 3600:.2f} h "
            f"(sum of mission wall times, mean {compute / len(got):.0f} s); first start to last "
            f"finish {(stamps[-1] - first).total_seconds() / 3600:.2f} h.")


def write_summary(path, arms, panel, rows, figures) -> Path:
    path = Path(path)
    path.write_text(markdown(arms, panel, rows, figures) + "\n")
    return path
