"""Rotate-then-drive go-to-point control for a differential-drive robot (Kobuki / Turtlebot2).

Pure: the controller sees a pose (x, y, yaw in the odometry frame) and the time, and returns a
velocity command (linear m/s, angular rad/s) and an outcome. The Turtlebot bridge node calls it
at a fixed rate with the latest odometry; tests call it with a simulated unicycle.

Control law, one call at a time:
1. within ``position_tolerance`` of the goal -> ARRIVED, zero command;
2. heading error > ``heading_tolerance`` -> rotate in place (P on the error, saturated at
   ``max_angular``, at least ``min_angular`` so static friction does not stall it); once driving,
   the robot only stops to rotate again when the error exceeds ``drive_heading_limit``;
3. otherwise drive: P on the distance (saturated at ``max_linear``) with a small heading
   correction; the speed is scaled down as cos(heading error) so it never drives sideways.
Failure outcomes: TIMEOUT when the goal takes longer than ``timeout``; BLOCKED when neither the
distance nor the heading error improved for ``stall_timeout`` (a wall, a box, stuck wheels).

``RouteController`` drives a route (the cell centres of ``grid_route.grid_path``) waypoint by
waypoint, one GoToPointController each (stall detection per waypoint), the whole route within
``timeout`` per move (``pause``: time spent waiting for a pose does not count); ``Backoff``
drives straight backwards a short distance (after a bump).

At the goal the route stops and arrives only once the pose has rested (moved less than
``rest_distance`` per update) for ``settle_time`` within ``settle_tolerance`` of the goal; at
rest farther away it drives back. Poses arrive late on a loaded laptop: a rehearsal at time
scale 5 under a load of 14 declared a goal reached on a pose 0.3 s old, stopped the robot
0.26 m past the cell centre, inside the box beside it, and measured the light there.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import Enum
from typing import Sequence


class Outcome(str, Enum):
    RUNNING = "running"
    ARRIVED = "arrived"
    TIMEOUT = "timeout"
    BLOCKED = "blocked"


class ControllerError(ValueError):
    """Controller parameters that cannot work (the message names the parameter)."""


@dataclass(frozen=True)
class ControllerParams:
    position_tolerance: float = 0.05    # m
    heading_tolerance: float = 0.15     # rad: rotate in place above this before driving
    drive_heading_limit: float = 0.6    # rad: while driving, stop and rotate above this
    max_linear: float = 0.2             # m/s (Kobuki: 0.7 max; 0.2 keeps the sensor steady)
    max_angular: float = 1.0            # rad/s
    min_angular: float = 0.15           # rad/s while rotating in place
    k_linear: float = 1.0               # 1/s
    k_angular: float = 2.0              # 1/s
    timeout: float = 30.0               # s per goal
    stall_timeout: float = 5.0          # s without progress -> BLOCKED
    stall_distance: float = 0.02        # m of distance decrease that counts as progress
    stall_angle: float = 0.05           # rad of heading-error decrease that counts as progress
    settle_time: float = 0.2            # s the pose must rest at the goal before it counts
    settle_tolerance: float = 0.1       # m: at rest farther than this from the goal: drive back
    rest_distance: float = 0.003        # m: a pose moving less than this per update is at rest

    def validate(self) -> "ControllerParams":
        for name in ("position_tolerance", "heading_tolerance", "max_linear", "max_angular",
                     "k_linear", "k_angular", "timeout", "stall_timeout", "stall_distance",
                     "stall_angle", "settle_time", "rest_distance"):
            if not getattr(self, name) > 0:
                raise ControllerError(f"{name} must be > 0, got {getattr(self, name)}")
        if not 0 <= self.min_angular <= self.max_angular:
            raise ControllerError(f"min_angular must be in [0, max_angular], got {self.min_angular}")
        if not self.settle_tolerance >= self.position_tolerance:
            raise ControllerError("settle_tolerance must be >= position_tolerance, got "
                                  f"{self.settle_tolerance} < {self.position_tolerance}")
        if not self.drive_heading_limit >= self.heading_tolerance:
            raise ControllerError("drive_heading_limit must be >= heading_tolerance, got "
                                  f"{self.drive_heading_limit} < {self.heading_tolerance}")
        return self


@dataclass(frozen=True)
class Command:
    linear: float = 0.0   # m/s along the robot's x axis
    angular: float = 0.0  # rad/s about z


STOP = Command()


def wrap_angle(a: float) -> float:
    """``a`` wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _clip(v: float, limit: float) -> float:
    return max(-limit, min(limit, v))


class GoToPointController:
    """One goal: call ``update(x, y, yaw, now)`` until the outcome is not RUNNING."""

    def __init__(self, goal_x: float, goal_y: float, start_time: float,
                 params: ControllerParams | None = None):
        self.params = (params or ControllerParams()).validate()
        self.goal = (float(goal_x), float(goal_y))
        self.start_time = float(start_time)
        self.outcome = Outcome.RUNNING
        self.driving = False
        self.distance = math.inf
        self._best = (math.inf, math.inf)   # best distance, best |heading error| since progress
        self._progress_time = float(start_time)

    def update(self, x: float, y: float, yaw: float, now: float) -> tuple[Command, Outcome]:
        if self.outcome is not Outcome.RUNNING:
            return STOP, self.outcome
        p = self.params
        dx, dy = self.goal[0] - x, self.goal[1] - y
        self.distance = math.hypot(dx, dy)
        if self.distance <= p.position_tolerance:
            return self._end(Outcome.ARRIVED)
        error = wrap_angle(math.atan2(dy, dx) - yaw)
        self._track_progress(self.distance, abs(error), now)
        if now - self.start_time > p.timeout:
            return self._end(Outcome.TIMEOUT)
        if now - self._progress_time > p.stall_timeout:
            return self._end(Outcome.BLOCKED)
        limit = p.drive_heading_limit if self.driving else p.heading_tolerance
        if abs(error) > limit:
            self.driving = False
            w = _clip(p.k_angular * error, p.max_angular)
            if abs(w) < p.min_angular:
                w = math.copysign(p.min_angular, error)
            return Command(0.0, w), Outcome.RUNNING
        self.driving = True
        v = min(p.k_linear * self.distance, p.max_linear) * max(math.cos(error), 0.0)
        return Command(v, _clip(p.k_angular * error, p.max_angular)), Outcome.RUNNING

    def _track_progress(self, distance: float, abs_error: float, now: float) -> None:
        best_d, best_e = self._best
        if distance < best_d - self.params.stall_distance or abs_error < best_e - self.params.stall_angle:
            self._best = (min(distance, best_d), min(abs_error, best_e))
            self._progress_time = now
        elif best_d == math.inf:
            self._best = (distance, abs_error)

    def pause(self, seconds: float) -> None:
        """``seconds`` of standing still that count towards neither timeout nor stall."""
        self.start_time += seconds
        self._progress_time += seconds

    def _end(self, outcome: Outcome) -> tuple[Command, Outcome]:
        self.outcome = outcome
        return STOP, outcome

    def describe(self, now: float) -> str:
        """One line for the action result's message."""
        return _describe(self.outcome, now - self.start_time, self.params.timeout,
                         self.params.stall_timeout, self.distance)


class RouteController:
    """One goal over a route: ``update(x, y, yaw, now)`` until the outcome is not RUNNING.

    ``waypoints`` are the points to pass in order (the last is the goal), ``cells`` the cell
    of each; the route may take ``params.timeout`` per move (``len(waypoints) - 1``, at least
    one: a robot already in the goal cell still drives to its centre)."""

    def __init__(self, waypoints: Sequence[tuple[float, float]], cells: Sequence[int],
                 start_time: float, params: ControllerParams | None = None):
        if not waypoints or len(waypoints) != len(cells):
            raise ValueError("a route needs one cell per waypoint and at least one waypoint")
        self.params = (params or ControllerParams()).validate()
        self.waypoints = [(float(x), float(y)) for x, y in waypoints]
        self.cells = [int(c) for c in cells]
        self.moves = len(self.waypoints) - 1
        self.timeout = self.params.timeout * max(1, self.moves)
        self.start_time = float(start_time)
        self.index = 0
        self._leg = GoToPointController(*self.waypoints[0], start_time,
                                        replace(self.params, timeout=math.inf))
        self.outcome = Outcome.RUNNING
        self._rest: tuple[tuple[float, float], float] | None = None   # (pose, since) at the goal

    @property
    def cell_ahead(self) -> int:
        """The cell of the waypoint the robot is driving to."""
        return self.cells[self.index]

    @property
    def distance(self) -> float:
        """Distance left along the route (to the current waypoint, then leg by leg)."""
        rest = sum(math.dist(a, b) for a, b in zip(self.waypoints[self.index:],
                                                    self.waypoints[self.index + 1:]))
        return self._leg.distance + rest

    def update(self, x: float, y: float, yaw: float, now: float) -> tuple[Command, Outcome]:
        if self.outcome is not Outcome.RUNNING:
            return STOP, self.outcome
        command, outcome = self._leg.update(x, y, yaw, now)
        while outcome is Outcome.ARRIVED and self.index + 1 < len(self.waypoints):
            self.index += 1
            self._leg = GoToPointController(*self.waypoints[self.index], now, self._leg.params)
            command, outcome = self._leg.update(x, y, yaw, now)
        if outcome is Outcome.ARRIVED:
            command, outcome = self._settle(x, y, yaw, now)
        if outcome is Outcome.RUNNING and now - self.start_time > self.timeout:
            command, outcome = STOP, Outcome.TIMEOUT
        self.outcome = outcome
        return command, outcome

    def _settle(self, x: float, y: float, yaw: float, now: float) -> tuple[Command, Outcome]:
        """At the goal: stand still until the pose has rested ``settle_time``; a robot at rest
        beyond ``settle_tolerance`` drives back to the goal on a new leg."""
        p, goal = self.params, self.waypoints[-1]
        if self._rest is None or math.dist(self._rest[0], (x, y)) >= p.rest_distance:
            self._rest = ((x, y), now)         # still moving (or the first pose since the stop)
            return STOP, Outcome.RUNNING
        if now - self._rest[1] < p.settle_time:
            return STOP, Outcome.RUNNING
        if math.dist(goal, (x, y)) <= p.settle_tolerance:
            return STOP, Outcome.ARRIVED
        self._rest = None
        self._leg = GoToPointController(*goal, now, self._leg.params)
        return self._leg.update(x, y, yaw, now)

    def pause(self, seconds: float) -> None:
        """The robot stood ``seconds`` waiting for a pose: that time counts towards neither
        the route's timeout nor the stall detection."""
        self.start_time += seconds
        self._leg.pause(seconds)

    def describe(self, now: float) -> str:
        """One line for the action result's message."""
        return _describe(self.outcome, now - self.start_time, self.timeout,
                         self.params.stall_timeout, self.distance,
                         f"{self.moves} move{'s' if self.moves != 1 else ''}",
                         f" on the way to cell {self.cell_ahead}")


class Backoff:
    """Straight backwards ``distance`` metres at ``speed`` (m/s), measured on the pose; done
    when there, or after twice the time it should take (a wall behind, stuck wheels)."""

    def __init__(self, x: float, y: float, distance: float, speed: float, start_time: float):
        self.start = (float(x), float(y))
        self.distance, self.speed = float(distance), float(speed)
        self.deadline = float(start_time) + 2.0 * self.distance / self.speed
        self.travelled = 0.0

    def update(self, x: float, y: float, now: float) -> Command | None:
        """The command to send, or None once done."""
        self.travelled = math.dist(self.start, (x, y))
        if self.travelled >= self.distance or now > self.deadline:
            return None
        return Command(-self.speed, 0.0)


def _describe(outcome: Outcome, elapsed: float, timeout: float, stall_timeout: float,
              distance: float, moves: str = "", towards: str = "") -> str:
    if outcome is Outcome.ARRIVED:
        return f"arrived in {elapsed:.1f} s" + (f" ({moves})" if moves else "")
    if outcome is Outcome.TIMEOUT:
        return (f"timeout: goal not reached within {timeout:g} s "
                f"({moves + ', ' if moves else ''}{distance:.2f} m to go)")
    if outcome is Outcome.BLOCKED:
        return f"blocked: no progress for {stall_timeout:g} s{towards} ({distance:.2f} m to go)"
    return f"running for {elapsed:.1f} s, {distance:.2f} m to go"


def integrate_unicycle(x: float, y: float, yaw: float, command: Command, dt: float
                       ) -> tuple[float, float, float]:
    """Exact unicycle motion under a constant command for ``dt`` seconds."""
    v, w = command.linear, command.angular
    if abs(w) < 1e-9:
        return x + v * dt * math.cos(yaw), y + v * dt * math.sin(yaw), yaw
    new_yaw = yaw + w * dt
    return (x + v / w * (math.sin(new_yaw) - math.sin(yaw)),
            y - v / w * (math.cos(new_yaw) - math.cos(yaw)), wrap_angle(new_yaw))
