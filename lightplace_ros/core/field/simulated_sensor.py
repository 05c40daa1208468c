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
    """Which stop the readings are of, and whether to write now. A pose of a later step than
    any seen starts stop ``step``. ``writing``: at a stop, and ``settle_time`` has passed since
    its pose and since the last ``hold`` (a configuration came). The robot leaving needs no
    rule: it moves only once the stop is measured, and readings taken on the way are stamped
    before the next stop, which the light sensor takes only from ``settle_time`` after its
    pose. Times are the receiver's (seconds, any monotonic clock)."""

    settle_time: float = 0.1
    step: int | None = None
    since: float = 0.0
    held: float = float("-inf")

    def on_pose(self, step: int, now: float) -> bool:
        """A pose; True when it starts a new stop."""
        if self.step is not None and step <= self.step:
            return False
        self.step, self.since = int(step), now
        return True

    def hold(self, now: float) -> None:
        """An input changed (a configuration): no readings for ``settle_time``."""
        self.held = now

    def writing(self, now: float) -> bool:
        return self.step is not None and now - max(self.since, self.held) >= self.settle_time
