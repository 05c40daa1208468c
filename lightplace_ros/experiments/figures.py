"""PNG figures of the studies (Agg backend): RMSE box plots, cumulative re-configurations,
system improvements per level beside the paper's numbers."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lightplace_ros.experiments.studies import LEVELS, Arm, Panel  # noqa: E402
from lightplace_ros.experiments.summary import (COMPARISONS, PAPER_IMPROVEMENT, arm_rows,  # noqa: E402
                                                cumulative_placements, improvement, system_arm)

DPI = 90


def _boxes(ax, arms: list[Arm], panel: Panel, rows: dict, labels=None) -> None:
    data = [[r["final_rmse"] for r in arm_rows(a, panel, rows)] for a in arms]
    positions = [i for i, d in enumerate(data) if d]
    ax.boxplot([data[i] for i in positions], positions=positions, widths=0.6,
               medianprops={"color": "tab:red"})
    ax.set_xticks(range(len(arms)), labels or [a.label for a in arms])
    ax.set_ylabel("final RMSE")
    ax.grid(axis="y", alpha=0.3)


def model_figures(arms, panel, rows, out: Path) -> dict[str, str]:
    fig, ax = plt.subplots(figsize=(4.5, 4), constrained_layout=True)
    _boxes(ax, arms, panel, rows)
    ax.set_title("Model study (level A, Every 10)")
    return {"model_rmse": _save(fig, out / "model_rmse.png")}


def trigger_figures(arms, panel, rows, out: Path) -> dict[str, str]:
    fig, ax = plt.subplots(figsize=(9, 4), constrained_layout=True)
    _boxes(ax, arms, panel, rows)
    ax.tick_params(axis="x", rotation=35)
    ax.set_title("Trigger study (level A, factor graph)")
    paths = {"trigger_rmse": _save(fig, out / "trigger_rmse.png")}
    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    steps = np.arange(1, panel.steps + 1)
    for i, arm in enumerate(arms):
        got = arm_rows(arm, panel, rows)
        if got:
            style = "-" if arm.settings.trigger == "logprob" else "--"
            ax.plot(steps, cumulative_placements(got, panel.steps), style, label=arm.label,
                    color=plt.cm.tab10(i % 10))
    ax.set(xlabel="step", ylabel="cumulative re-configurations (mean over runs)",
           title="Cumulative re-configurations")
    ax.legend(fontsize=8, ncol=2)
    ax.grid(alpha=0.3)
    paths["trigger_cumulative"] = _save(fig, out / "trigger_cumulative.png")
    return paths


def system_figures(arms, panel, rows, out: Path) -> dict[str, str]:
    names = sorted({a.label.split("/")[1] for a in arms},
                   key=["baseline", "proposed", "improved"].index)
    fig, axes = plt.subplots(1, len(LEVELS), figsize=(11, 4), constrained_layout=True)
    for ax, level in zip(axes, LEVELS):
        level_arms = [system_arm(arms, level, n) for n in names]
        _boxes(ax, level_arms, panel, rows, labels=names)
        ax.set_title(f"level {level}")
    fig.suptitle("System study: final RMSE")
    paths = {"system_rmse": _save(fig, out / "system_rmse.png")}

    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    width = 0.8 / (len(COMPARISONS) + 1)
    x = np.arange(len(LEVELS))
    ax.bar(x, [PAPER_IMPROVEMENT[lv] for lv in LEVELS], width, color="0.7",
           label="paper: proposed vs baseline")
    for j, (better, reference) in enumerate(COMPARISONS, start=1):
        meds, scatter = [], []
        for i, level in enumerate(LEVELS):
            b, r = system_arm(arms, level, better), system_arm(arms, level, reference)
            med, per_env = improvement(b, r, panel, rows) if b and r else (np.nan, {})
            meds.append(med)
            scatter += [(i + j * width, v) for v in per_env.values()]
        color = plt.cm.tab10(j - 1)
        ax.bar(x + j * width, meds, width, color=color, alpha=0.75, label=f"ours: {better} vs {reference}")
        if scatter:
            ax.scatter(*np.array(scatter).T, s=10, color="k", zorder=3)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xticks(x + width * len(COMPARISONS) / 2, [f"level {lv}" for lv in LEVELS])
    ax.set_ylabel("improvement in final RMSE (%)")
    ax.set_title("Median over environments of per-environment improvement (dots: environments)")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    paths["system_improvement"] = _save(fig, out / "system_improvement.png")
    return paths


FIGURES = {"model": model_figures, "trigger": trigger_figures, "system": system_figures}


def make_figures(arms: list[Arm], panel: Panel, rows: dict, out) -> dict[str, str]:
    """Every figure of the studies present in ``arms``: {name: file name relative to out}."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict[str, str] = {}
    for study, make in FIGURES.items():
        study_arms = [a for a in arms if a.study == study]
        if study_arms:
            paths.update(make(study_arms, panel, rows, out))
    return paths


def _save(fig, path: Path) -> str:
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path.name
