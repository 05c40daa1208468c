"""The Kobuki's safety sensors and battery as the bridge sees them (pure).

Events (kobuki_ros_interfaces BumperEvent, CliffEvent, WheelDropEvent) give one sensor's new
state; ``Hazards`` keeps which are active and names them the way results and ``/diagnostics``
show them ("bumper: centre", "cliff: left", "wheel drop: right"). A cliff seen or a wheel
dropped refuses goals until it clears; a bumper only stops the goal it hit. Battery levels are
the Kobuki driver's defaults (kobuki_node_params.yaml: low 14.0 V, dangerous 13.2 V, full
16.5 V); ``SensorState.battery`` is in 0.1 V.
"""
from __future__ import annotations

import math

import numpy as np

from lightplace_ros.core.light.world import World

BUMPERS = ("left", "centre", "right")      # BumperEvent.LEFT, CENTER, RIGHT
CLIFFS = ("left", "centre", "right")       # CliffEvent.LEFT, CENTER, RIGHT
WHEELS = ("left", "right")                 # WheelDropEvent.LEFT, RIGHT


def _name(names: tuple[str, ...], index: int) -> str:
    return names[index] if 0 <= index < len(names) else f"#{index}"


class Hazards:
    """Which cliff sensors see a cliff and which wheels are dropped. Each ``on_*`` returns
    the reason to stop for (a press, a cliff, a drop), None for a release."""

    def __init__(self):
        self.cliffs: set[str] = set()
        self.dropped: set[str] = set()

    @staticmethod
    def on_bumper(bumper: int, pressed: bool) -> str | None:
        return f"bumper: {_name(BUMPERS, bumper)}" if pressed else None

    def on_cliff(self, sensor: int, cliff: bool) -> str | None:
        return self._latch(self.cliffs, _name(CLIFFS, sensor), cliff, "cliff")

    def on_wheel_drop(self, wheel: int, dropped: bool) -> str | None:
        return self._latch(self.dropped, _name(WHEELS, wheel), dropped, "wheel drop")

    @staticmethod
    def _latch(active: set[str], name: str, on: bool, kind: str) -> str | None:
        if on:
            active.add(name)
            return f"{kind}: {name}"
        active.discard(name)
        return None

    def refusal(self) -> str | None:
        """Why no goal may start now (None: none)."""
        reasons = ([f"wheel drop: {w}" for w in sorted(self.dropped)]
                   + [f"cliff: {c}" for c in sorted(self.cliffs)])
        return "; ".join(reasons) or None


def battery_volts(raw: int) -> float:
    """``SensorState.battery`` (0.1 V units) in volts."""
    return raw / 10.0


def check_battery_limits(warn_v: float, critical_v: float) -> None:
    if not 0 < critical_v < warn_v:
        raise ValueError(f"battery limits need 0 < battery_critical_v < battery_warn_v, got "
                         f"{critical_v} and {warn_v}")


def behind_is_free(world: World, x: float, y: float, yaw: float, distance: float,
                   blocked=()) -> bool:
    """Whether backing straight up ``distance`` from grid pose (x, y, yaw) stays clear: the
    path is obstacle-free and the cell one spacing behind is a free, unblocked cell."""
    back = np.array([x - distance * math.cos(yaw), y - distance * math.sin(yaw)])
    behind = np.array([x - world.spacing * math.cos(yaw), y - world.spacing * math.sin(yaw)])
    if not world.in_workspace(behind) or not world.line_of_sight((x, y), back):
        return False
    cell = world.nearest_cell(behind)
    return bool(world.free_mask[cell]) and cell not in set(blocked)
