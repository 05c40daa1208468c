"""PNG figures of the studies, per regime (Agg backend): RMSE box plots, cumulative
re-configurations, the operator-cost view (RMSE against re-configurations per mission) and the
system improvements per level with their bootstrap intervals beside the paper's numbers."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lightplace_ros.experiments.studies import LEVELS, Arm, Panel  # noqa: E402
from lightplace_ros.experiments.comparisons import (PAPER_IMPROVEMENT, arm_rows,  # noqa: E402
                                                    compare, find_arm)
from lightplace_ros.experiments.summary import COMPARISONS, cumulative_placements  # noqa: E402

DPI = 90


def _boxes(ax, arms: list[Arm], panel: Panel, rows: dict, labels=None,
           column: str = "final_rmse") -> None:
    data = [[r[column] for r in arm_rows(a, panel, rows)] for a in arms]
    positions = [i for i, d in enumerate(data) if d]
    ax.boxplot([data[i] for i in positions], positions=positions, widths=0.6,
               medianprops={"color": "tab:red"})
    ax.set_xticks(range(len(arms)), labels or [a.label for a in arms])
    ax.set_ylabel(column.replace("_", " ").replace("rmse", "RMSE"))
    ax.grid(axis="y", alpha=0.3)


def model_figures(arms, panel, rows, out: Path, regime: str) -> dict[str, str]:
    fig, axes = plt.subplots(1, 2, figsize=(7, 4), constrained_layout=True)
    for ax, column in zip(axes, ("final_rmse", "mean_rmse")):
        _boxes(ax, arms, panel, rows, column=column)
    fig.suptitle(f"Model study (level A, Every 10), regime {regime}")
    return {f"{regime}_model_rmse": _save(fig, out / f"{regime}_model_rmse.png")}


def trigger_figures(arms, panel, rows, out: Path, regime: str) -> dict[str, str]:
    fig, axes = plt.subplots(2, 1, figsize=(10, 7), sharex=True, constrained_layout=True)
    for ax, column in zip(axes, ("final_rmse", "mean_rmse")):
        _boxes(ax, arms, panel, rows, column=column)
    axes[1].tick_params(axis="x", rotation=35)
    fig.suptitle(f"Trigger study (level A, factor graph), regime {regime}")
    paths = {f"{regime}_trigger_rmse": _save(fig, out / f"{regime}_trigger_rmse.png")}

    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    steps = np.arange(1, panel.steps + 1)
    for i, arm in enumerate(arms):
        got = arm_rows(arm, panel, rows)
        if got:
            style = "-" if arm.settings.trigger == "logprob" else "--"
            ax.plot(steps, cumulative_placements(got, panel.steps), style, label=arm.label,
                    color=plt.cm.tab20(i % 20))
    ax.set(xlabel="step", ylabel="cumulative re-configurations (mean over runs)",
           title=f"Cumulative re-configurations, regime {regime}")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    paths[f"{regime}_trigger_cumulative"] = _save(fig, out / f"{regime}_trigger_cumulative.png")

    fig, ax = plt.subplots(figsize=(7.5, 5), constrained_layout=True)
    for i, arm in enumerate(arms):
        got = arm_rows(arm, panel, rows)
        if not got:
            continue
        recon = np.array([r["n_placements"] - 1 for r in got], dtype=float)
        mean_rmse = np.array([r["mean_rmse"] for r in got])
        q = np.percentile(mean_rmse, [25, 50, 75])
        ax.errorbar(recon.mean(), q[1], yerr=[[q[1] - q[0]], [q[2] - q[1]]], fmt="o",
                    capsize=3, color=plt.cm.tab20(i % 20), label=arm.label)
    ax.set(xlabel="re-configurations per mission (mean; each is an operator's walk on the robot)",
           ylabel="mean-over-steps RMSE (median, IQR)",
           title=f"Operator cost against light quality, regime {regime}")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    paths[f"{regime}_trigger_operator_cost"] = _save(
        fig, out / f"{regime}_trigger_operator_cost.png")
    return paths


def system_figures(arms, panel, rows, out: Path, regime: str) -> dict[str, str]:
    names = ["baseline", "proposed", "improved"]
    fig, axes = plt.subplots(1, len(LEVELS), figsize=(11, 4), constrained_layout=True)
    for ax, level in zip(axes, LEVELS):
        level_arms = [find_arm(arms, "system", f"{level}/{n}", regime) for n in names]
        _boxes(ax, [a for a in level_arms if a], panel, rows, labels=names)
        ax.set_title(f"level {level}")
    fig.suptitle(f"System study: final RMSE, regime {regime}")
    paths = {f"{regime}_system_rmse": _save(fig, out / f"{regime}_system_rmse.png")}

    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    width = 0.8 / (len(COMPARISONS) + 1)
    x = np.arange(len(LEVELS))
    ax.bar(x, [PAPER_IMPROVEMENT[lv] for lv in LEVELS], width, color="0.7",
           label="paper: proposed vs baseline")
    for j, (better, reference) in enumerate(COMPARISONS, start=1):
        for i, level in enumerate(LEVELS):
            b = find_arm(arms, "system", f"{level}/{better}", regime)
            r = find_arm(arms, "system", f"{level}/{reference}", regime)
            if not (b and r):
                continue
            c = compare(b, r, panel, rows)
            if np.isfinite(c.estimate):
                ax.bar(i + j * width, c.estimate, width, color=plt.cm.tab10(j - 1), alpha=0.75,
                       yerr=[[c.estimate - c.low], [c.high - c.estimate]], capsize=3,
                       label=f"ours: {better} vs {reference}" if i == 0 else None)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xticks(x + width * len(COMPARISONS) / 2, [f"level {lv}" for lv in LEVELS])
    ax.set_ylabel("improvement in final RMSE (%)")
    ax.set_title(f"Paper statistic with paired 95 % bootstrap interval, regime {regime}")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    paths[f"{regime}_system_improvement"] = _save(fig, out / f"{regime}_system_improvement.png")
    return paths


FIGURES = {"model": model_figures, "trigger": trigger_figures, "system": system_figures}


def make_figures(arms: list[Arm], panel: Panel, rows: dict, out) -> dict[str, str]:
    """Every figure of the studies present in ``arms``: {name: file name relative to out}."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict[str, str] = {}
    for regime in dict.fromkeys(a.regime for a in arms):
        for study, make in FIGURES.items():
            study_arms = [a for a in arms if a.study == study and a.regime == regime]
            if study_arms:
                paths.update(make(study_arms, panel, rows, out, regime))
    return paths


def _save(fig, path: Path) -> str:
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path.name
