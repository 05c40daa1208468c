"""The studies of paper section VI as lists of mission settings.

A study is a set of *arms* (one system variant each, at one task level) run on the same panel of
environments x seeds. Env seeds are 1..envs, run seeds 0..seeds-1. Arms of different studies
with identical settings (e.g. the model study's residual GP + Every 10 and the system study's
level-A baseline) are the same missions: the runner keys runs by their settings and runs each
once.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

from lightplace_ros.core.mission import MissionSettings

STUDY_NAMES = ("model", "trigger", "system")
#: the order runs are executed in: the system study (the paper's headline numbers, and level A
#: shared with the others) first, the trigger study (the costliest) last
RUN_ORDER = ("system", "model", "trigger")
LEVELS = ("A", "B", "C")

#: The paper's optimiser for the paper's systems; our default placer for the improved system.
PAPER_PLACER = "nelder-mead"
IMPROVED_PLACER = "improved"

#: trigger arms of the trigger study: (label, trigger, parameter), in plotting order
TRIGGER_ARMS = (
    ("First Step", "first", 0.0),
    ("Last Step", "last", 0.0),
    ("Every 5", "every", 5.0),
    ("Every 10", "every", 10.0),
    ("Every 20", "every", 20.0),
    ("Logprob 1.03", "logprob", 1.03),
    ("Logprob 1.05", "logprob", 1.05),
    ("Logprob 1.07", "logprob", 1.07),
    ("Logprob 1.1", "logprob", 1.1),
    ("Logprob 1.2", "logprob", 1.2),
)

#: the systems of the system study: label -> (model, trigger, parameter, placer)
SYSTEM_ARMS = {
    "baseline": ("gp", "every", 10.0, PAPER_PLACER),
    "proposed": ("factor-graph", "logprob", 1.07, PAPER_PLACER),
    # our improved system: the improved placer (lower placement objective) and Every 10 instead
    # of Logprob 1.07, which here re-configures on ~80 of 100 steps (README, Trigger), i.e. asks an
    # operator to move the lights almost every step, and costs ~4x the compute. Chosen before the
    # full run from the finding and a 2-mission pilot (no RMSE difference); RESULTS.md reports how
    # it fares.
    "improved": ("factor-graph", "every", 10.0, IMPROVED_PLACER),
}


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
    """One system variant of a study: a label and its settings (env_seed/seed filled per run)."""

    study: str
    label: str
    settings: MissionSettings

    def runs(self, panel: Panel) -> list[MissionSettings]:
        return [replace(self.settings, env_seed=e, seed=s, steps=panel.steps)
                for e in panel.env_seeds for s in panel.run_seeds]


def mission(level: str, model: str, trigger: str, param: float, placer: str) -> MissionSettings:
    return MissionSettings(level=level, model=model, trigger=trigger, trigger_param=float(param),
                           placer=placer)


def model_arms() -> list[Arm]:
    """Level A, re-configuring every 10 steps: factor graph vs residual GP (paper Fig. 4)."""
    return [Arm("model", label, mission("A", model, "every", 10, PAPER_PLACER))
            for label, model in (("factor graph", "factor-graph"), ("residual GP", "gp"))]


def trigger_arms() -> list[Arm]:
    """Level A, factor graph: the triggers of paper Fig. 5 and 6."""
    return [Arm("trigger", label, mission("A", "factor-graph", trigger, param, PAPER_PLACER))
            for label, trigger, param in TRIGGER_ARMS]


def system_arms() -> list[Arm]:
    """Levels A, B, C: baseline, proposed (paper Fig. 7) and our improved system."""
    return [Arm("system", f"{level}/{name}", mission(level, *SYSTEM_ARMS[name]))
            for level in LEVELS for name in SYSTEM_ARMS]


ARMS = {"model": model_arms, "trigger": trigger_arms, "system": system_arms}


def study_arms(names) -> list[Arm]:
    """The arms of the named studies ("all" = every study), in study order."""
    names = list(STUDY_NAMES) if "all" in names else list(names)
    return [arm for name in STUDY_NAMES if name in names for arm in ARMS[name]()]


def all_runs(arms: list[Arm], panel: Panel) -> list[MissionSettings]:
    """Every mission of the arms on the panel, each once, study by study.

    Studies run in ``RUN_ORDER``; within a study the runs of one world (level, env seed) are adjacent, so a worker mostly
    reuses its cached transport basis of that world (``core.mission.transport_basis``).
    """
    keyed = []
    for arm_index, arm in enumerate(arms):
        study_index = RUN_ORDER.index(arm.study)
        for settings in arm.runs(panel):
            keyed.append(((study_index, settings.level, settings.env_seed, arm_index,
                           settings.seed), settings))
    seen, runs = set(), []
    for _, settings in sorted(keyed, key=lambda item: item[0]):
        if settings not in seen:
            seen.add(settings)
            runs.append(settings)
    return runs
