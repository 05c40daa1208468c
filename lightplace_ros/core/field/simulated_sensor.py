"""The pure parts of the simulated lux sensor (``nodes/simulated_lux_node.py``) of a rehearsal.

A rehearsal resumed after a SIGKILL must measure what an uninterrupted one measures, although
the light sensor node takes "the first N readings after the stop" at whatever moment its
processes (re)start. So the readings of a stop are a fixed cycle: stop ``step``'s j-th reading
is the true light plus ``stop_noise(...)[j % cycle]``, the noise drawn from the stop's own
stream (``core.seeding``: component ``simulated_lux``, the mission's seeds and the step). With
``cycle`` = N any N consecutive readings of a stop hold the same values, so their median and
spread do not depend on which N the light sensor took.

A reading written after the robot left a stop and before the next pose reached the sensor
would be taken for the next stop: :class:`StopWatch` says when the robot is at a stop (from
its pose until odometry shows it moving), and the sensor writes only then. It also holds the
readings for a moment after each pose and configuration: a restarted sensor receives the pose
and configuration histories in bursts, and a reading written between two messages of a burst
would be of a past stop or light.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lightplace_ros.core.light.scenario import INTENSITY_CONSTANT
from lightplace_ros.core.seeding import component_rng

COMPONENT = "simulated_lux"


def stop_noise(env_seed: int, seed: int, step: int, cycle: int, std: float) -> np.ndarray:
    """(cycle,) the noise of stop ``step``'s readings, model units: ``cycle`` normal draws of
    standard deviation ``std`` (0 = noise-free) from the stop's own stream."""
    if int(cycle) != cycle or cycle < 1:
        raise ValueError(f"cycle must be a positive integer, got {cycle}")
    if not std >= 0:
        raise ValueError(f"noise std must be >= 0, got {std}")
    return std * component_rng(COMPONENT, env_seed, seed, step).standard_normal(int(cycle))


def sensor_value(model_value: float, sensor_constant: float) -> float:
    """A model-units light in sensor units (``sensor_constant`` = the calibrated units at 1 m
    of a light at full brightness), never below 0 as a real lux sensor."""
    return max(0.0, float(model_value) * sensor_constant / INTENSITY_CONSTANT)


def reading_line(model_value: float, sensor_constant: float) -> str:
    """One line as a lux sketch prints it: ``412.53 lx``."""
    return f"{sensor_value(model_value, sensor_constant):.2f} lx\n"


@dataclass
class StopWatch:
    """Whether the robot is at a stop. A pose of a later step than any seen starts stop
    ``step``; odometry received ``settle_time`` seconds or more after that pose that shows a
    non-zero twist, or a position more than ``tolerance`` metres from the first such odometry,
    ends it (the robot left) until the next pose. Odometry within ``settle_time`` of the pose
    is the base coming to rest (a tick sent before the stop command reached it, a message on
    its way), not a departure. ``writing``: at a stop, and ``settle_time`` has passed since
    its pose and since the last ``hold`` (a configuration came). Times are the receiver's
    (seconds, any monotonic clock)."""

    settle_time: float = 0.1
    tolerance: float = 0.001
    step: int | None = None
    since: float = 0.0
    held: float = float("-inf")
    reference: tuple[float, float] | None = None
    departed: bool = False

    def on_pose(self, step: int, now: float) -> bool:
        """A pose; True when it starts a new stop."""
        if self.step is not None and step <= self.step:
            return False
        self.step, self.since, self.reference, self.departed = int(step), now, None, False
        return True

    def on_odom(self, x: float, y: float, moving: bool, now: float) -> bool:
        """Odometry (``moving``: its twist is not zero); True when it ends the stop."""
        if self.step is None or self.departed or now - self.since < self.settle_time:
            return False
        if self.reference is None:
            self.reference = (x, y)
        if moving or math.hypot(x - self.reference[0], y - self.reference[1]) > self.tolerance:
            self.departed = True
        return self.departed

    def hold(self, now: float) -> None:
        """An input changed (a configuration): no readings for ``settle_time``."""
        self.held = now

    @property
    def at_stop(self) -> bool:
        return self.step is not None and not self.departed

    def writing(self, now: float) -> bool:
        return self.at_stop and now - max(self.since, self.held) >= self.settle_time
