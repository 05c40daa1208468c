"""Comparing the arms of the studies on the results CSV's runs.

Every comparison "arm P over arm B" is reported two ways on one statistic:
- the paper's aggregation (Fig. 7): per environment, the medians over seeds give
  ``100 (med_B - med_P) / med_B``; the number is the median of these over environments;
- a paired 95 % bootstrap interval of that same statistic: (env, seed) pairs, each carrying
  both arms' values, are resampled with replacement ``BOOTSTRAP_SAMPLES`` times (seeded).
It is computed for the final RMSE (the paper's metric) and for the RMSE averaged over all steps
(the anytime view: how good the light was while the robot worked).

Below ``summary.py`` (the markdown tables) and ``claims.py`` (the paper's claims), which both
read their numbers here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lightplace_ros.experiments.results import run_key
from lightplace_ros.experiments.studies import Arm, Panel

#: paper section VI-B: median improvement of proposed over baseline in final RMSE
PAPER_IMPROVEMENT = {"A": 7.9, "B": 7.5, "C": 9.8}
#: the metrics every comparison is made on: column -> label
METRICS = {"final_rmse": "final RMSE", "mean_rmse": "mean RMSE over steps"}
BOOTSTRAP_SAMPLES = 2000
EARLY_STEPS = 50


@dataclass(frozen=True)
class Comparison:
    """``better`` over ``reference`` on one metric: the paper's statistic, its CI, per env."""

    estimate: float
    low: float
    high: float
    per_env: dict
    pairs: int

    def text(self) -> str:
        if not np.isfinite(self.estimate):
            return "no data"
        return f"{self.estimate:+.1f} % [{self.low:+.1f}, {self.high:+.1f}]"


def arm_rows(arm: Arm, panel: Panel, rows: dict) -> list[dict]:
    """The finished runs of an arm on the panel (missing runs left out)."""
    return [rows[k] for k in (run_key(s) for s in arm.runs(panel)) if k in rows]


def _paper_statistic(envs: np.ndarray, better: np.ndarray, reference: np.ndarray) -> float:
    per_env = [100.0 * (np.median(reference[envs == e]) - np.median(better[envs == e]))
               / np.median(reference[envs == e]) for e in np.unique(envs)]
    return float(np.median(per_env))


def compare(better: Arm, reference: Arm, panel: Panel, rows: dict,
            column: str = "final_rmse") -> Comparison:
    """The improvement of ``better`` over ``reference`` on ``column`` (see module docstring)."""
    b = {(r["settings"].env_seed, r["settings"].seed): r[column] for r in arm_rows(better, panel, rows)}
    r = {(x["settings"].env_seed, x["settings"].seed): x[column]
         for x in arm_rows(reference, panel, rows)}
    keys = sorted(set(b) & set(r))
    return compare_values(np.array([k[0] for k in keys]), np.array([b[k] for k in keys]),
                          np.array([r[k] for k in keys]))


def compare_values(envs: np.ndarray, better: np.ndarray, reference: np.ndarray) -> Comparison:
    """``compare`` on paired values: pair i is environment ``envs[i]`` with ``better[i]`` and
    ``reference[i]`` (one environment: the improvement of the medians over the pairs; the field
    study's rooms, ``field_study.py``)."""
    envs, vb, vr = (np.asarray(a) for a in (envs, better, reference))
    if not len(envs):
        return Comparison(float("nan"), float("nan"), float("nan"), {}, 0)
    per_env = {int(e): 100.0 * (np.median(vr[envs == e]) - np.median(vb[envs == e]))
               / np.median(vr[envs == e]) for e in np.unique(envs)}
    low, high = paired_interval(len(envs), lambda idx: _paper_statistic(envs[idx], vb[idx],
                                                                         vr[idx]))
    return Comparison(_paper_statistic(envs, vb, vr), low, high, per_env, len(envs))


def paired_interval(pairs: int, statistic, samples: int = BOOTSTRAP_SAMPLES) -> tuple[float, float]:
    """The 95 % bootstrap interval of ``statistic(idx)`` over ``pairs`` pairs resampled with
    replacement (``idx``: the indices drawn), ``samples`` times from a fixed seed."""
    rng = np.random.default_rng(20261215)
    drawn = [statistic(rng.integers(0, pairs, size=pairs)) for _ in range(samples)]
    low, high = np.percentile(drawn, [2.5, 97.5])
    return float(low), float(high)


def early_share(got: list[dict]) -> tuple[float, float, float]:
    """Share of all re-configurations of these runs made in steps 1..EARLY_STEPS, with a 95 %
    bootstrap interval over runs (nan when none re-configured)."""
    counts = np.array([[sum(1 for s in r["placement_steps"][1:] if s <= EARLY_STEPS),
                        len(r["placement_steps"]) - 1] for r in got]).reshape(-1, 2)
    if counts[:, 1].sum() == 0:
        return float("nan"), float("nan"), float("nan")
    rng = np.random.default_rng(20261215)
    samples = []
    for _ in range(BOOTSTRAP_SAMPLES):
        pick = counts[rng.integers(0, len(counts), size=len(counts))]
        if pick[:, 1].sum():
            samples.append(pick[:, 0].sum() / pick[:, 1].sum())
    low, high = np.percentile(samples, [2.5, 97.5])
    return float(counts[:, 0].sum() / counts[:, 1].sum()), float(low), float(high)


def find_arm(arms: list[Arm], study: str, label: str, regime: str) -> Arm | None:
    for arm in arms:
        if arm.study == study and arm.label == label and arm.regime == regime:
            return arm
    return None
