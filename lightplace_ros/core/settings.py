"""What determines a mission (``MissionSettings``) and the names its settings choose from.

Kept apart from the mission loop and light of imports (no scipy, gtsam or light model), so a
command can check its flags and refuse a bad one before it pays for the algorithms.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from lightplace_ros.core.seeding import component_rng

#: named systems: (model, trigger, trigger parameter, placer). The paper's two systems use the
#: paper's Nelder-Mead placer, as in the system study (experiments/studies.py); the proposed
#: system with our placer is the third, and the default of ``lightplace mission``/``graph``.
#: What each one is: docs/concepts.md, "The systems".
SYSTEMS = {
    "proposed": ("factor-graph", "logprob", 1.07, "nelder-mead"),
    "baseline": ("gp", "every", 10, "nelder-mead"),
    "proposed-improved": ("factor-graph", "logprob", 1.07, "improved"),
}
#: the system of ``lightplace mission``/``graph`` without ``--system`` (= MissionSettings())
DEFAULT_SYSTEM = "proposed-improved"
#: the settings a system fixes, in the order of its SYSTEMS tuple
SYSTEM_SETTINGS = ("model", "trigger", "trigger_param", "placer")
#: the parameter a trigger takes when the system's is for another trigger (Logprob alpha,
#: Every-n period; first and last take none)
TRIGGER_DEFAULT_PARAMS = {"logprob": 1.07, "every": 10, "first": 0.0, "last": 0.0}
#: the largest integer setting: the nodes declare them as ROS integers in 0..2^31-1
#: (nodes/mission_parameters.py), so a larger one would pass here and stop every node
INT32_MAX = 2**31 - 1
MODELS = ("factor-graph", "gp")
TRIGGERS = ("logprob", "every", "first", "last")
PLACERS = ("nelder-mead", "improved")
PLANNERS = ("pomcpow", "greedy", "random")
#: what Logprob watches (core/decision/trigger_statistic.py)
STATISTICS = ("exact", "authors", "placement")


class MissionError(ValueError):
    """Mission settings that cannot run (the message names the setting)."""


@dataclass(frozen=True)
class MissionSettings:
    """Everything that determines a mission. Same settings -> same mission, bit for bit."""

    level: str = "A"
    env_seed: int = 1
    seed: int = 0
    steps: int = 100
    model: str = "factor-graph"
    trigger: str = "logprob"
    trigger_param: float = 1.07
    placer: str = "improved"          # "nelder-mead" is the paper's optimiser (slower, worse)
    planner: str = "pomcpow"
    sensor_noise_std: float = 1.0
    planner_depth: int = 0            # planning horizon in moves; 0 = params/planner.yaml's (15)
    fixed_brightness: float = 0.0     # lights that cannot be dimmed always shine at this; 0 = dimmable
    trigger_statistic: str = "authors"  # what Logprob watches: core/decision/trigger_statistic.py
    regime: str = "default"           # overrides of the level: params/regimes.yaml
    max_reconfigurations: int = 0     # re-placements allowed after the initial one; 0 = unlimited
    min_steps_between_reconfigurations: int = 0   # steps from one placement to the next; 0 = any

    @classmethod
    def for_system(cls, system: str, **overrides) -> "MissionSettings":
        if system not in SYSTEMS:
            raise MissionError(f"unknown system {system!r}; choose one of {sorted(SYSTEMS)}")
        model, trigger, param, placer = SYSTEMS[system]
        if overrides.get("trigger") not in (None, trigger):
            trigger = overrides["trigger"]
            param = TRIGGER_DEFAULT_PARAMS.get(trigger, param)
        base = cls(model=model, trigger=trigger, trigger_param=param, placer=placer)
        return replace(base, **{k: v for k, v in overrides.items() if v is not None})

    def validate(self) -> None:
        for name, value, choices in (("model", self.model, MODELS), ("trigger", self.trigger, TRIGGERS),
                                     ("placer", self.placer, PLACERS),
                                     ("trigger_statistic", self.trigger_statistic, STATISTICS),
                                     ("planner", self.planner, PLANNERS)):
            if value not in choices:
                raise MissionError(f"{name} must be one of {', '.join(choices)}; got {value!r}")
        for name, low in (("env_seed", 0), ("seed", 0), ("steps", 1), ("planner_depth", 0),
                          ("max_reconfigurations", 0), ("min_steps_between_reconfigurations", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or not low <= value <= INT32_MAX:
                meaning = " (0 = unlimited)" if "reconfigurations" in name else ""
                raise MissionError(f"{name} must be an integer in {low}..{INT32_MAX}{meaning}, "
                                   f"got {value}")
        if self.trigger == "every" and (int(self.trigger_param) != self.trigger_param
                                        or self.trigger_param < 1):
            raise MissionError(f"the Every-n period (trigger_param) must be a positive integer, "
                               f"got {self.trigger_param}")
        if self.trigger == "logprob" and not 1.0 <= self.trigger_param < float("inf"):
            raise MissionError(f"the Logprob alpha (trigger_param) must be a finite number >= 1, "
                               f"got {self.trigger_param}")
        if not self.sensor_noise_std >= 0:
            raise MissionError(f"sensor_noise_std must be >= 0, got {self.sensor_noise_std}")
        if not 0.0 <= self.fixed_brightness <= 1.0:
            raise MissionError("fixed_brightness must be in [0, 1] (0 = dimmable lights), got "
                               f"{self.fixed_brightness}")

    def rng(self, component: str) -> np.random.Generator:
        """The random stream of one component of this mission."""
        return component_rng(component, self.env_seed, self.seed)


def system_settings(system: str) -> dict:
    """The settings ``system`` fixes ({model, trigger, trigger_param, placer}), the parameter
    a float (the nodes declare it as a ROS double: an integer 10 in a params file stops them);
    MissionError for an unknown name."""
    if system not in SYSTEMS:
        raise MissionError(f"unknown system {system!r}; choose one of {', '.join(SYSTEMS)}")
    values = dict(zip(SYSTEM_SETTINGS, SYSTEMS[system]))
    values["trigger_param"] = float(values["trigger_param"])
    return values


def system_of(settings) -> str | None:
    """The name of the system whose settings ``settings`` (MissionSettings or a dict of them)
    has, or None when they are no named system's (a component study's arm, an override)."""
    get = settings.get if isinstance(settings, dict) else lambda name: getattr(settings, name)
    for name, values in SYSTEMS.items():
        if all(get(key) == value for key, value in zip(SYSTEM_SETTINGS, values)):
            return name
    return None
