"""When to re-configure the lights (paper IV-D): Logprob, Every n, First Step, Last Step.

Protocol with the mission loop: steps are numbered 1..total_steps; step 0 is the initial
placement, after which the loop calls ``reset(0)``. After each belief update at step t it calls
``should_reconfigure(t, statistic_t)`` (the statistic: core/decision/trigger_statistic.py);
when that returns True the placer runs and the loop calls ``reset(t)``.
"""
from __future__ import annotations

import math


class TriggerError(ValueError):
    """A trigger name or parameter that cannot be used (the message says why)."""


class Trigger:
    """Base class: never re-configures; subclasses override ``should_reconfigure``."""

    def should_reconfigure(self, step: int, log_likelihood: float) -> bool:
        return False

    def reset(self, step: int) -> None:
        """Called after every placement (including the initial one at step 0)."""


class Logprob(Trigger):
    """Re-configure when log L_t has fallen significantly below its max since the last placement.

    The paper's test ``log L_t < alpha * max_{tau in [t_c, t-1]} log L_tau`` (alpha >= 1) only
    means "fallen below the max" for a negative max: for a positive max, alpha * max lies above
    it and would fire always. We use ``threshold = max - (alpha - 1) * |max|``, identical to the
    paper for max < 0 and a drop of (alpha - 1) * |max| below the max for any sign (for max = 0
    any negative value fires). The max runs over the values seen since the last ``reset``, so
    the first call after a reset only records its value: the paper's tau ranges over
    [t_c, t-1], and we take log L_{t_c} to be the first belief with a measurement under the
    configuration placed at t_c (why: ``core.mission.Reconfigurer.placed``).
    """

    def __init__(self, alpha: float = 1.07) -> None:
        if not (alpha >= 1.0 and math.isfinite(alpha)):
            raise TriggerError(f"Logprob alpha must be a finite number >= 1, got {alpha}")
        self.alpha = float(alpha)
        self.best: float | None = None

    def threshold(self) -> float | None:
        if self.best is None:
            return None
        return self.best - (self.alpha - 1.0) * abs(self.best)

    def should_reconfigure(self, step: int, log_likelihood: float) -> bool:
        limit = self.threshold()
        fire = limit is not None and log_likelihood < limit
        self.best = log_likelihood if self.best is None else max(self.best, log_likelihood)
        return fire

    def reset(self, step: int) -> None:
        self.best = None


class EveryN(Trigger):
    """Re-configure at steps n, 2n, 3n, ... (the paper's best baseline: n = 10)."""

    def __init__(self, n: int = 10) -> None:
        if int(n) != n or n < 1:
            raise TriggerError(f"EveryN n must be a positive integer, got {n}")
        self.n = int(n)

    def should_reconfigure(self, step: int, log_likelihood: float) -> bool:
        return step > 0 and step % self.n == 0


class FirstStep(Trigger):
    """Keep the initial (analytical-model) configuration for the whole mission."""


class LastStep(Trigger):
    """Re-configure once, at the final step ``total_steps`` (sampling without interleaving)."""

    def __init__(self, total_steps: int) -> None:
        if int(total_steps) != total_steps or total_steps < 1:
            raise TriggerError(f"LastStep total_steps must be a positive integer, got {total_steps}")
        self.total_steps = int(total_steps)

    def should_reconfigure(self, step: int, log_likelihood: float) -> bool:
        return step == self.total_steps


_TRIGGERS = {"logprob": Logprob, "every_n": EveryN, "first_step": FirstStep, "last_step": LastStep}


def make_trigger(name: str, **params) -> Trigger:
    """Build a trigger by name ('logprob', 'every_n', 'first_step', 'last_step'; '-' works too)."""
    key = name.strip().lower().replace("-", "_").replace(" ", "_")
    if key not in _TRIGGERS:
        raise TriggerError(f"unknown trigger {name!r}; choose one of {sorted(_TRIGGERS)}")
    try:
        return _TRIGGERS[key](**params)
    except TypeError as exc:
        raise TriggerError(f"bad parameters {params} for trigger {key!r}: {exc}") from None


class ReconfigurationBudget(Trigger):
    """Any trigger, held to a budget: at most ``max_reconfigurations`` re-placements after the
    initial one, and at least ``min_steps_between`` steps after the last placement before the
    next (0 = no limit, for either). In the field every re-placement is a person's walk.

    The wrapped trigger is asked at every step, so its history (e.g. Logprob's running max) is
    the same whether or not the budget lets it act; a firing the budget refuses is dropped, not
    postponed. ``reconfigurations`` counts the placements after step 0.
    """

    def __init__(self, trigger: Trigger, max_reconfigurations: int = 0,
                 min_steps_between: int = 0) -> None:
        for name, value in (("max_reconfigurations", max_reconfigurations),
                            ("min_steps_between_reconfigurations", min_steps_between)):
            if int(value) != value or value < 0:
                raise TriggerError(f"{name} must be an integer >= 0 (0 = unlimited), got {value}")
        self.trigger = trigger
        self.max_reconfigurations = int(max_reconfigurations)
        self.min_steps_between = int(min_steps_between)
        self.reconfigurations = 0
        self.last_placement_step = 0

    def allows(self, step: int) -> bool:
        """Whether the budget lets a re-placement happen at ``step``."""
        spent = bool(self.max_reconfigurations) and \
            self.reconfigurations >= self.max_reconfigurations
        return not spent and step - self.last_placement_step >= self.min_steps_between

    def should_reconfigure(self, step: int, log_likelihood: float) -> bool:
        return self.trigger.should_reconfigure(step, log_likelihood) and self.allows(step)

    def reset(self, step: int) -> None:
        if step > 0:
            self.reconfigurations += 1
        self.last_placement_step = step
        self.trigger.reset(step)

    def state(self) -> dict:
        """The history of this trigger and the wrapped one, as plain JSON data (every trigger
        keeps its history in plain-number attributes)."""
        return {"budget": {"reconfigurations": self.reconfigurations,
                           "last_placement_step": self.last_placement_step},
                "trigger": dict(vars(self.trigger))}

    def restore(self, state: dict) -> None:
        """Continue from a ``state()``: the same firings follow."""
        self.reconfigurations = int(state["budget"]["reconfigurations"])
        self.last_placement_step = int(state["budget"]["last_placement_step"])
        vars(self.trigger).update(state["trigger"])
