"""The studies of paper section VI as lists of mission settings, for every study regime.

A study is a set of *arms* (one system variant each, at one task level) run on the same panel of
environments x seeds, in each regime of ``REGIMES`` (params/regimes.yaml). Env seeds are
1..envs, run seeds 0..seeds-1. Arms of different studies with identical settings are the same
missions: the runner keys runs by their settings and runs each once.

Component studies (model, trigger) give every arm the same strong placer (``STRONG_PLACER``), so
that an arm that re-configures more does not also get more optimiser effort of a weak
optimiser; the paper's systems keep the paper's Nelder-Mead placer.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

from lightplace_ros.core.mission import MissionSettings
from lightplace_ros.core.settings import SYSTEMS

STUDY_NAMES = ("model", "trigger", "system")
#: the order runs are executed in, within each regime (regimes in ``REGIMES`` order): the
#: trigger study (the cheapest per run, and the question of how often an operator walks out)
#: first, the system study (the Nelder-Mead systems, the costliest) last, so an interrupted
#: sweep has whole studies of the first regime to report
RUN_ORDER = ("trigger", "model", "system")
LEVELS = ("A", "B", "C")
#: the regimes every study runs in (docs/experiments.md; RESULTS.md says why these)
REGIMES = ("default", "dim-unknown")

PAPER_PLACER = "nelder-mead"
STRONG_PLACER = "improved"
#: what Logprob watches unless an arm says otherwise (the mission default)
DEFAULT_STATISTIC = MissionSettings().trigger_statistic
#: the statistics compared at alpha 1.07 beside the default (core/decision/trigger_statistic.py)
STATISTIC_LABELS = {"exact": "exact std", "authors": "authors' std", "placement": "placement std"}

#: trigger arms of the trigger study: (label, trigger, parameter, statistic), in plotting order
TRIGGER_ARMS = (
    ("First Step", "first", 0.0, DEFAULT_STATISTIC),
    ("Last Step", "last", 0.0, DEFAULT_STATISTIC),
    ("Every 5", "every", 5.0, DEFAULT_STATISTIC),
    ("Every 10", "every", 10.0, DEFAULT_STATISTIC),
    ("Every 20", "every", 20.0, DEFAULT_STATISTIC),
    *((f"Logprob {alpha:g}", "logprob", alpha, DEFAULT_STATISTIC)
      for alpha in (1.03, 1.05, 1.07, 1.1, 1.2)),
    *((f"Logprob 1.07 ({label})", "logprob", 1.07, statistic)
      for statistic, label in STATISTIC_LABELS.items() if statistic != DEFAULT_STATISTIC),
)

#: the systems of the system study: label -> (model, trigger, parameter, placer), the named
#: systems of core.settings.SYSTEMS ("improved" is "proposed-improved": the proposed system
#: with our placer, which isolates what the placer adds)
SYSTEM_ARMS = {label: SYSTEMS[system] for label, system in (
    ("baseline", "baseline"), ("proposed", "proposed"), ("improved", "proposed-improved"))}


@dataclass(frozen=True)
class Panel:
    """Environments x seeds x steps every arm of a study runs on."""

    envs: int = 5
    seeds: int = 5
    steps: int = 100

    @property
    def env_seeds(self) -> tuple[int, ...]:
        return tuple(range(1, self.envs + 1))

    @property
    def run_seeds(self) -> tuple[int, ...]:
        return tuple(range(self.seeds))


@dataclass(frozen=True)
class Arm:
    """One system variant of a study in one regime: a label and its settings (env_seed/seed
    filled per run)."""

    study: str
    label: str
    settings: MissionSettings

    @property
    def regime(self) -> str:
        return self.settings.regime

    def runs(self, panel: Panel) -> list[MissionSettings]:
        return [replace(self.settings, env_seed=e, seed=s, steps=panel.steps)
                for e in panel.env_seeds for s in panel.run_seeds]


def mission(level: str, model: str, trigger: str, param: float, placer: str, regime: str,
            statistic: str = DEFAULT_STATISTIC) -> MissionSettings:
    return MissionSettings(level=level, model=model, trigger=trigger, trigger_param=float(param),
                           placer=placer, regime=regime, trigger_statistic=statistic)


def model_arms(regime: str) -> list[Arm]:
    """Level A, re-configuring every 10 steps: factor graph vs residual GP (paper Fig. 4)."""
    return [Arm("model", label, mission("A", model, "every", 10, STRONG_PLACER, regime))
            for label, model in (("factor graph", "factor-graph"), ("residual GP", "gp"))]


def trigger_arms(regime: str) -> list[Arm]:
    """Level A, factor graph: the triggers of paper Fig. 5 and 6, and the Logprob statistics."""
    return [Arm("trigger", label, mission("A", "factor-graph", trigger, param, STRONG_PLACER,
                                          regime, statistic))
            for label, trigger, param, statistic in TRIGGER_ARMS]


def system_arms(regime: str) -> list[Arm]:
    """Levels A, B, C: baseline, proposed (paper Fig. 7) and the proposed system with our placer."""
    return [Arm("system", f"{level}/{name}", mission(level, *SYSTEM_ARMS[name], regime))
            for level in LEVELS for name in SYSTEM_ARMS]


ARMS = {"model": model_arms, "trigger": trigger_arms, "system": system_arms}


def study_arms(names, regimes=REGIMES) -> list[Arm]:
    """The arms of the named studies ("all" = every study) in every regime, regime by regime."""
    names = list(STUDY_NAMES) if "all" in names else list(names)
    return [arm for regime in regimes for name in STUDY_NAMES if name in names
            for arm in ARMS[name](regime)]


def all_runs(arms: list[Arm], panel: Panel) -> list[MissionSettings]:
    """Every mission of the arms on the panel, each once, regime by regime, study by study.

    Regimes run in ``REGIMES`` order (others after them), studies in ``RUN_ORDER``; within a
    study the runs of one world (level, env seed) are adjacent, so a worker mostly reuses its
    cached transport basis and reference points of that world.
    """
    keyed = []
    for arm_index, arm in enumerate(arms):
        regime_index = REGIMES.index(arm.regime) if arm.regime in REGIMES else len(REGIMES)
        study_index = RUN_ORDER.index(arm.study)
        for settings in arm.runs(panel):
            keyed.append(((regime_index, arm.regime, study_index, settings.level,
                           settings.env_seed, arm_index, settings.seed), settings))
    seen, runs = set(), []
    for _, settings in sorted(keyed, key=lambda item: item[0]):
        if settings not in seen:
            seen.add(settings)
            runs.append(settings)
    return runs
