"""One light-placement request as an operator handles it, whatever the operator looks at: the
rules the terminal prompt (``operator_prompt.py``) and the operator page (``operator_web/``)
share, as plain functions and one class (no ROS, no I/O).

- A light cannot stand outside the workspace or inside an obstacle (:func:`light_problem`, the
  simulator's rule): reporting it there is refused, and a request with such a light cannot be
  confirmed: report where it really stands, or abort.
- Lights are numbered from 1.
- Confirming returns the positions as reported; every other ending (abort, timeout, withdrawn,
  stopped) returns the request unchanged with ``accepted`` false.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lightplace_ros.core.light.world import World


def light_problem(world: World, position) -> str:
    """Why a light cannot stand at ``position`` ('' when it can): the rule ``m`` and confirming
    share, the simulator's (``LightConfiguration.validate``)."""
    point = np.asarray(position, dtype=float).reshape(1, 2)
    if not world.in_workspace(point)[0]:
        x0, y0, x1, y1 = world.bounds
        return f"outside the workspace [{x0:g}, {x1:g}] x [{y0:g}, {y1:g}]"
    if world.in_obstacle(point)[0]:
        return "inside an obstacle"
    return ""


@dataclass
class Outcome:
    accepted: bool
    positions: np.ndarray
    message: str
    ask_again: bool = False


class Placement:
    """The lights of one request: as requested and as the operator reports them now."""

    def __init__(self, world: World, positions, brightness, config_id: int, step: int,
                 timeout: float, started: float):
        self.world = world
        self.positions = np.array(positions, dtype=float).reshape(-1, 2)
        self.requested = self.positions.copy()
        self.brightness = None if brightness is None else np.asarray(brightness, dtype=float)
        self.config_id, self.step = int(config_id), int(step)
        self.timeout = timeout
        self.started = started
        self.deadline = started + timeout

    def move(self, light: int, x: float, y: float) -> str:
        """Light ``light`` (1-based) really stands at (x, y): '' when taken, else why not."""
        if not 1 <= light <= len(self.positions):
            return f"there is no light {light} (lights 1 to {len(self.positions)})"
        problem = light_problem(self.world, (x, y))
        if problem:
            return f"not accepted: light {light} at ({x:.2f}, {y:.2f}) would be {problem}"
        self.positions[light - 1] = (x, y)
        return ""

    def problems(self) -> list[str]:
        """Why the lights as reported cannot be confirmed (empty: they can)."""
        return [f"light {n} {light_problem(self.world, p)}"
                for n, p in enumerate(self.positions, 1) if light_problem(self.world, p)]

    def moved(self) -> list[str]:
        return [f"light {n} moved to ({p[0]:.2f}, {p[1]:.2f})"
                for n, p in enumerate(self.positions, 1)
                if not np.array_equal(p, self.requested[n - 1])]

    def confirm(self) -> Outcome:
        """Call only when :meth:`problems` is empty."""
        moved = self.moved()
        return Outcome(True, self.positions.copy(), "confirmed by the operator"
                       + (": " + "; ".join(moved) if moved else ""))

    def abort(self) -> Outcome:
        return Outcome(False, self.requested, "aborted by the operator")

    def timed_out(self, now: float) -> Outcome | None:
        if now < self.deadline:
            return None
        return Outcome(False, self.requested, f"operator did not confirm within {self.timeout:g} s")

    def withdraw(self, reason: str) -> Outcome:
        return Outcome(False, self.requested, f"withdrawn: {reason}")

    def stop(self, reason: str) -> Outcome:
        """The operator's server itself stops before an answer: the placer may ask again."""
        return Outcome(False, self.requested, f"operator prompt stopped ({reason}) before an "
                                              f"answer", ask_again=True)
