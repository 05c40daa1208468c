"""The pure parts of the simulated lux sensor (``nodes/simulated_lux_node.py``) of a rehearsal.

A rehearsal resumed after a SIGKILL must measure what an uninterrupted one measures, although
the light sensor node takes "the first N readings stamped ``settle_time`` after a stop's pose"
at whatever moment its processes (re)start. So what the sensor writes depends only on where the
robot is and which lights are in place, never on when a message arrived: while the robot is in
cell c (its odometry's nearest cell) under configuration f, the j-th reading since it came
there (or since f came) is the true light of c plus ``dwell_noise(...)[j % cycle]``, drawn from
the stream of (c, f) (``core.seeding``: component ``simulated_lux``, the mission's seeds, c
and f). With ``cycle`` = N any N consecutive readings of a dwell hold the same values, so their
median and spread do not depend on which N the light sensor took. The robot arrives at a stop
well inside its cell (within the bridge's position tolerance), so every reading stamped after
the stop's settle time is of that cell, whenever the stop's pose reached anyone. (An earlier
version keyed the noise by the stop's step, learnt from the pose: a pose that reached the
sensor late let a reading of the last stop into the next one's buffer, 1 stop in ~700 under
load.) The price: the same cell under the same lights, visited twice, reads the same values.

:class:`Dwell` also holds the readings for ``settle_time`` after each change of cell or
configuration: a restarted sensor receives the configuration history in a burst, and a
reading written between two of its messages would be of a past light.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lightplace_ros.core.light.scenario import INTENSITY_CONSTANT
from lightplace_ros.core.seeding import component_rng

COMPONENT = "simulated_lux"


def dwell_noise(env_seed: int, seed: int, cell: int, config_id: int, cycle: int,
                std: float) -> np.ndarray:
    """(cycle,) the noise of the readings in ``cell`` under configuration ``config_id`` (-1:
    none yet), model units: ``cycle`` normal draws of standard deviation ``std`` (0 =
    noise-free) from that dwell's own stream."""
    if int(cycle) != cycle or cycle < 1:
        raise ValueError(f"cycle must be a positive integer, got {cycle}")
    if not std >= 0:
        raise ValueError(f"noise std must be >= 0, got {std}")
    return std * component_rng(COMPONENT, env_seed, seed, cell, config_id + 1).standard_normal(
        int(cycle))


def sensor_value(model_value: float, sensor_constant: float) -> float:
    """A model-units light in sensor units (``sensor_constant`` = the calibrated units at 1 m
    of a light at full brightness), never below 0 as a real lux sensor."""
    return max(0.0, float(model_value) * sensor_constant / INTENSITY_CONSTANT)


def reading_line(model_value: float, sensor_constant: float) -> str:
    """One line as a lux sketch prints it: ``412.53 lx``."""
    return f"{sensor_value(model_value, sensor_constant):.2f} lx\n"


@dataclass
class Dwell:
    """Where the readings are taken: the robot's cell and the configuration in place, and
    ``j``, the readings written since either changed. ``writing``: a cell is known, and
    ``settle_time`` has passed since the last change. Times are the receiver's (seconds, any
    monotonic clock)."""

    settle_time: float = 0.1
    cell: int | None = None
    config_id: int = -1
    since: float = 0.0
    j: int = 0

    def on_cell(self, cell: int, now: float) -> bool:
        """The robot's cell now; True when it is another one (a new dwell)."""
        if cell == self.cell:
            return False
        self.cell, self.since, self.j = int(cell), now, 0
        return True

    def on_configuration(self, config_id: int, now: float) -> bool:
        """The configuration in place now; True when it is another one (a new dwell)."""
        if config_id == self.config_id:
            return False
        self.config_id, self.since, self.j = int(config_id), now, 0
        return True

    def writing(self, now: float) -> bool:
        return self.cell is not None and now - self.since >= self.settle_time
