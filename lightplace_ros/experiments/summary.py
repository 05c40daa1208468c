"""Numbers of the studies from the results CSV, and the markdown summary beside the paper's.

Improvement of system P over system B at one level, as the paper reports it (Fig. 7): per
environment, the medians over seeds of the final RMSE give ``100 (med_B - med_P) / med_B``; the
level's number is the median of these over environments.
"""
from __future__ import annotations

import os
import platform
from datetime import datetime, timedelta
from pathlib import Path

import numpy as np

from lightplace_ros.experiments.results import run_key
from lightplace_ros.experiments.studies import LEVELS, Arm, Panel

#: paper section VI-B: median improvement of proposed over baseline in final RMSE
PAPER_IMPROVEMENT = {"A": 7.9, "B": 7.5, "C": 9.8}
#: pairs (better, reference) reported per level
COMPARISONS = (("proposed", "baseline"), ("improved", "baseline"), ("improved", "proposed"))


def arm_rows(arm: Arm, panel: Panel, rows: dict) -> list[dict]:
    """The finished runs of an arm on the panel (missing runs left out)."""
    return [rows[k] for k in (run_key(s) for s in arm.runs(panel)) if k in rows]


def by_env(arm: Arm, panel: Panel, rows: dict) -> dict[int, list[float]]:
    out: dict[int, list[float]] = {}
    for row in arm_rows(arm, panel, rows):
        out.setdefault(row["settings"].env_seed, []).append(row["final_rmse"])
    return out


def improvement(better: Arm, reference: Arm, panel: Panel, rows: dict) -> tuple[float, dict]:
    """(median over environments, {env: improvement %}) of ``better`` over ``reference``."""
    b, r = by_env(better, panel, rows), by_env(reference, panel, rows)
    per_env = {e: 100.0 * (np.median(r[e]) - np.median(b[e])) / np.median(r[e])
               for e in sorted(set(b) & set(r))}
    return (float(np.median(list(per_env.values()))) if per_env else float("nan")), per_env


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
    return "-" if not np.isfinite(value) else format(value, spec)


def _stats(values) -> str:
    if not len(values):
        return "| - | - | - |"
    q1, med, q3 = np.percentile(values, [25, 50, 75])
    return f"| {med:.3f} | {q1:.3f} - {q3:.3f} | {np.mean(values):.3f} |"


def _count(arm_list, panel, rows) -> tuple[int, int]:
    done = sum(len(arm_rows(a, panel, rows)) for a in arm_list)
    return done, len(arm_list) * panel.envs * panel.seeds


def system_arm(arms: list[Arm], level: str, name: str) -> Arm | None:
    for arm in arms:
        if arm.study == "system" and arm.label == f"{level}/{name}":
            return arm
    return None


def markdown(arms: list[Arm], panel: Panel, rows: dict, figures: dict[str, str]) -> str:
    """The summary: per study a table of our numbers (and the paper's where it gives them)."""
    lines = ["# lightplace experiments (paper section VI)", "",
             f"Panel: env seeds 1..{panel.envs} x run seeds 0..{panel.seeds - 1}, "
             f"{panel.steps} steps per mission. RMSE is the final RMSE of the true light against "
             "the desired map over free cells. Paper systems use the paper's Nelder-Mead placer.", ""]
    lines += [_timing_line(arms, panel, rows), "", f"Machine: {machine()}.", ""]
    studies = [s for s in ("model", "trigger", "system") if any(a.study == s for a in arms)]
    for study in studies:
        study_arms = [a for a in arms if a.study == study]
        done, total = _count(study_arms, panel, rows)
        title = {"model": "Model study (level A, re-configure every 10 steps)",
                 "trigger": "Trigger study (level A, factor graph)",
                 "system": "System study (levels A, B, C)"}[study]
        lines += [f"## {title}", "", f"{done} of {total} runs finished.", ""]
        reference = _reference_arm(study, study_arms)
        ref_col = f" vs {reference.label.split('/')[-1]} (%) |" if reference else ""
        lines += ["| arm | median RMSE | IQR | mean RMSE | mean re-configurations | mean wall (s) |"
                  + ref_col, "|---|---|---|---|---|---|" + ("---|" if reference else "")]
        for arm in study_arms:
            got = arm_rows(arm, panel, rows)
            values = [r["final_rmse"] for r in got]
            placements = _num(np.mean([r["n_placements"] - 1 for r in got]) if got else np.nan)
            wall = _num(np.mean([r["wall_seconds"] for r in got]) if got else np.nan)
            line = f"| {arm.label} {_stats(values)} {placements} | {wall} |"
            if reference:
                ref = _reference_arm(study, study_arms, arm)
                line += (f" {_num(improvement(arm, ref, panel, rows)[0], '+.1f')} |"
                         if ref is not arm else " - |")
            lines.append(line)
        lines.append("")
        if study == "model":
            fg, gp = study_arms
            med, per_env = improvement(fg, gp, panel, rows)
            lines += [f"Factor graph over residual GP: median improvement {med:.1f} % "
                      f"(per environment: {_fmt_env(per_env)}). The paper reports "
                      "\"a large reduction in final RMSE\" without a number.", ""]
        if study == "trigger":
            lines += ["Paper: Logprob 1.07 lowest RMSE; Every 10 best of Every n; First Step and "
                      "Last Step worst. Re-configurations exclude the initial placement; the last "
                      "column is the improvement over Every 10 in final RMSE (per environment "
                      "from medians over seeds, median over environments).", ""]
        if study == "system":
            lines += ["Improvement in final RMSE (per environment from medians over seeds, then "
                      "the median over environments):", "",
                      "| level | proposed vs baseline (ours) | paper | improved vs baseline | "
                      "improved vs proposed |", "|---|---|---|---|---|"]
            for level in LEVELS:
                cells = []
                for better, reference in COMPARISONS:
                    b, r = system_arm(arms, level, better), system_arm(arms, level, reference)
                    med, _ = improvement(b, r, panel, rows) if b and r else (float("nan"), {})
                    cells.append(f"{med:.1f} %")
                lines.append(f"| {level} | {cells[0]} | {PAPER_IMPROVEMENT[level]} % | "
                             f"{cells[1]} | {cells[2]} |")
            lines += ["", "Per environment (proposed vs baseline, %):", ""]
            for level in LEVELS:
                b, r = system_arm(arms, level, "proposed"), system_arm(arms, level, "baseline")
                if b and r:
                    lines.append(f"- {level}: {_fmt_env(improvement(b, r, panel, rows)[1])}")
            lines.append("")
        for name in (f"{study}_rmse", f"{study}_cumulative", f"{study}_improvement"):
            if name in figures:
                lines += [f"![{name}]({figures[name]})", ""]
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


def _reference_arm(study: str, arms: list[Arm], arm: Arm | None = None) -> Arm | None:
    """The arm improvements are reported against: Every 10 (trigger study), the same level's
    baseline (system study); none for the model study (its two arms are compared below)."""
    for other in arms:
        if study == "trigger" and other.label == "Every 10":
            return other
        if study == "system" and other.label.endswith("/baseline") and (
                arm is None or other.settings.level == arm.settings.level):
            return other
    return None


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


def _fmt_env(per_env: dict) -> str:
    return ", ".join(f"env {e}: {v:+.1f}" for e, v in per_env.items()) or "no data"


def write_summary(path, arms, panel, rows, figures) -> Path:
    path = Path(path)
    path.write_text(markdown(arms, panel, rows, figures) + "\n")
    return path
