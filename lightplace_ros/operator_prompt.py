"""Operator placement prompt (field): a person places the lights the placer asks for.

Runs in its own terminal (``lightplace operator --params-file params/field.yaml``; ``ros2
launch`` does not forward stdin) and serves the action ``apply_configuration``
(lightplace_msgs/ApplyConfiguration) in place of the simulator. For each goal it prints an
ASCII map of the grid (obstacles ``#``, robot ``R``, light ``1``..``9``, ``a``.. beyond nine,
``*`` for several lights in one cell), one line per light (position in metres, grid cell and,
when the lights are dimmable, brightness), then waits for one of
- ``y``: every light stands as shown -> accepted, ``applied`` = the request;
- ``m N X Y``: light N really stands at (X, Y) metres (world frame) -> remembered, map redrawn;
  ``applied`` carries the adjusted positions, which the placer publishes and the belief uses;
- ``a``: abort -> accepted = false, the goal is aborted; the placer pauses the mission.
No answer within ``response_timeout`` seconds, or a closed input, is an abort with a message
saying so. While the operator works, feedback (state "waiting for the operator", seconds
waited) goes out every ``feedback_period`` seconds. A cancelled goal withdraws the prompt with a
line telling the operator not to place the lights, and ends canceled (accepted = false). With
``fixed_brightness`` > 0 the lights cannot be dimmed: no brightness is shown and ``applied``
reports every light at that brightness.
The map and parsing are plain functions (no ROS), tested on their own.
"""
from __future__ import annotations

import os
import select
import sys
import time
from dataclasses import dataclass

import numpy as np

from lightplace_ros.core.light.lighting import LightConfiguration, LightingError
from lightplace_ros.core.light.world import World

_LABELS = "123456789abcdefghijklmnopqrstuvwxyz"
HELP = ("y = every light stands as shown | m N X Y = light N really stands at X Y (metres) | "
        "a = abort (mission pauses)")


def render_map(world: World, positions: np.ndarray, robot_cell: int | None = None) -> str:
    """The grid, top row (largest y) first; columns and rows numbered."""
    grid = [["." if world.free_mask[world.cell_of(c, r)] else "#" for c in range(world.nx)]
            for r in range(world.ny)]
    if robot_cell is not None and 0 <= robot_cell < world.n_cells:
        c, r = world.col_row(robot_cell)
        grid[r][c] = "R"
    for i, p in enumerate(np.asarray(positions, dtype=float).reshape(-1, 2)):
        c, r = world.col_row(world.nearest_cell(p))
        grid[r][c] = _LABELS[i] if grid[r][c] in ".#R" else "*"
    lines = ["     " + " ".join(f"{c % 10}" for c in range(world.nx))]
    for r in reversed(range(world.ny)):
        lines.append(f"{r:3d}  " + " ".join(grid[r]))
    lines.append("     R robot, # obstacle, 1.. lights, * several lights in one cell")
    return "\n".join(lines)


def describe_lights(world: World, positions: np.ndarray, brightness: np.ndarray | None) -> str:
    out = []
    for i, p in enumerate(np.asarray(positions, dtype=float).reshape(-1, 2)):
        c, r = world.col_row(world.nearest_cell(p))
        line = f"  light {_LABELS[i]}: x = {p[0]:.2f} m, y = {p[1]:.2f} m (column {c}, row {r})"
        if brightness is not None:
            line += f", brightness {100 * brightness[i]:.0f} %"
        out.append(line)
    return "\n".join(out)


@dataclass(frozen=True)
class Answer:
    kind: str                 # "confirm", "move", "abort", "invalid"
    light: int = -1           # 0-based, for "move"
    x: float = 0.0
    y: float = 0.0
    error: str = ""


def parse_answer(line: str, n_lights: int) -> Answer:
    words = line.strip().lower().split()
    if not words:
        return Answer("invalid", error="type y, m N X Y or a")
    if words[0] in ("y", "yes", "ok", "confirm"):
        return Answer("confirm")
    if words[0] in ("a", "abort", "q", "quit"):
        return Answer("abort")
    if words[0] in ("m", "move"):
        if len(words) != 4 or words[1] not in _LABELS[:n_lights]:
            return Answer("invalid", error=f"usage: m N X Y with N one of "
                          f"{', '.join(_LABELS[:n_lights])} and X Y in metres")
        try:
            x, y = float(words[2]), float(words[3])
        except ValueError:
            return Answer("invalid", error=f"X and Y must be numbers (metres), got {words[2:]}")
        return Answer("move", _LABELS.index(words[1]), x, y)
    return Answer("invalid", error=f"unknown answer {line.strip()!r}; {HELP}")


@dataclass
class Outcome:
    accepted: bool
    positions: np.ndarray
    message: str


class Prompt:
    """The interaction for one request, driven by its caller: the constructor shows the map,
    each ``poll`` handles what the operator typed since the last one (never blocks) and returns
    the :class:`Outcome` once there is one; ``withdraw`` ends it early (a cancelled request)."""

    def __init__(self, world: World, positions, brightness, timeout: float, robot_cell=None,
                 stdin=None, stdout=None, title: str = "", now: float | None = None):
        self.world = world
        self.stdin = stdin or sys.stdin
        self.stdout = stdout or sys.stdout
        self.positions = np.array(positions, dtype=float).reshape(-1, 2)
        self.requested = self.positions.copy()
        self.brightness = None if brightness is None else np.asarray(brightness, dtype=float)
        self.robot_cell = robot_cell
        self.timeout = timeout
        self.started = time.monotonic() if now is None else now
        self.deadline = self.started + timeout
        self._pending = ""
        self._say(f"\n=== {title} ===" if title else "")
        self._show(self.started)

    def _say(self, text: str) -> None:
        self.stdout.write(text + "\n")
        self.stdout.flush()

    def _show(self, now: float) -> None:
        self._say(render_map(self.world, self.positions, self.robot_cell))
        self._say(describe_lights(self.world, self.positions, self.brightness))
        self._say(HELP)
        self.stdout.write(f"confirm? [y / m N X Y / a] ({max(0.0, self.deadline - now):.0f} s left): ")
        self.stdout.flush()

    def poll(self, now: float | None = None) -> Outcome | None:
        now = time.monotonic() if now is None else now
        while select.select([self.stdin], [], [], 0)[0]:
            data = os.read(self.stdin.fileno(), 4096).decode(errors="replace")
            if not data:
                self._say("\ninput closed: the configuration is NOT applied")
                return Outcome(False, self.requested, "operator input closed")
            self._pending += data
            while "\n" in self._pending:
                line, self._pending = self._pending.split("\n", 1)
                outcome = self._answer(line, now)
                if outcome is not None:
                    return outcome
        if now >= self.deadline:
            self._say("\ntimeout: no confirmation, the configuration is NOT applied")
            return Outcome(False, self.requested, f"operator did not confirm within {self.timeout:g} s")
        return None

    def withdraw(self, reason: str) -> Outcome:
        self._say(f"\nwithdrawn: {reason}; do NOT place these lights (the configuration is "
                  f"NOT applied)")
        return Outcome(False, self.requested, f"withdrawn: {reason}")

    def _answer(self, line: str, now: float) -> Outcome | None:
        answer = parse_answer(line, len(self.positions))
        if answer.kind == "confirm":
            moved = [f"light {_LABELS[i]} moved to ({p[0]:.2f}, {p[1]:.2f})"
                     for i, p in enumerate(self.positions) if not np.array_equal(p, self.requested[i])]
            self._say("confirmed" + (": " + "; ".join(moved) if moved else ""))
            return Outcome(True, self.positions, "confirmed by the operator"
                           + (": " + "; ".join(moved) if moved else ""))
        if answer.kind == "abort":
            self._say("aborted: the configuration is NOT applied, the mission pauses")
            return Outcome(False, self.requested, "aborted by the operator")
        if answer.kind == "invalid":
            self._say(answer.error)
        else:
            trial = self.positions.copy()
            trial[answer.light] = (answer.x, answer.y)
            try:
                LightConfiguration(positions=trial[answer.light:answer.light + 1],
                                   brightness=np.ones(1)).validate(self.world)
            except LightingError as exc:
                self._say(f"not accepted: {exc}")
            else:
                self.positions = trial
                self._say(f"light {_LABELS[answer.light]} now at ({answer.x:.2f}, {answer.y:.2f})")
        self._show(now)
        return None


# --- the ROS node --------------------------------------------------------------------------
POLL_PERIOD_S = 0.1     # how often the node reads the terminal, checks cancel and the timeout


def _make_node(**node_options):
    from rclpy.action import ActionServer, CancelResponse
    from rclpy.node import Node
    from rclpy.task import Future

    from lightplace_msgs.action import ApplyConfiguration
    from lightplace_msgs.msg import CellPose

    from lightplace_ros import conversions
    from lightplace_ros.nodes.mission_parameters import declare_double, declare_mission_parameters
    from lightplace_ros.nodes.qos import LATCHED

    class OperatorPromptNode(Node):
        def __init__(self, **node_options):
            super().__init__("operator", **node_options)
            settings, scenario = declare_mission_parameters(self)
            self.world = scenario.world
            self.timeout = declare_double(self, "response_timeout", 600.0,
                                          "abort a request not confirmed within this long (s)", 0.0)
            self.feedback_period = declare_double(
                self, "feedback_period", 1.0, "publish action feedback this often while the "
                "operator works (s)", POLL_PERIOD_S)
            self.fixed_brightness = settings.fixed_brightness   # the placer plans with it too
            self.robot_cell: int | None = None
            self.prompt: Prompt | None = None
            self.goal_handle = None
            self.done: Future | None = None
            self.last_feedback = 0.0
            self.create_subscription(CellPose, "robot_pose", self.on_pose, LATCHED)
            self._action = ActionServer(self, ApplyConfiguration, "apply_configuration",
                                        self.on_goal, cancel_callback=self.on_cancel)
            self.create_timer(POLL_PERIOD_S, self.on_poll)
            print(f"operator prompt ready: waiting for light configurations "
                  f"(grid {self.world.nx}x{self.world.ny}, {self.world.spacing} m)", flush=True)

        def on_pose(self, msg) -> None:
            self.robot_cell = msg.cell

        @staticmethod
        def on_cancel(_goal_handle) -> CancelResponse:
            return CancelResponse.ACCEPT     # on_poll withdraws the prompt

        async def on_goal(self, goal_handle):
            config = goal_handle.request.configuration
            result = ApplyConfiguration.Result()
            try:
                requested = conversions.configuration_from_msg(config)
                if self.prompt is not None:
                    raise ValueError("the operator is still placing another configuration")
            except ValueError as exc:
                result.message = f"configuration {config.config_id} refused: {exc}"
                self.get_logger().error(result.message)
                goal_handle.abort()
                return result
            fixed = self.fixed_brightness > 0
            self.goal_handle, self.done = goal_handle, Future()
            self.prompt = Prompt(
                self.world, requested.positions, None if fixed else requested.brightness,
                self.timeout, self.robot_cell,
                title=f"configuration {config.config_id} (step {config.step}): place "
                      f"{len(requested.positions)} lights")
            self.last_feedback = self.prompt.started
            outcome = await self.done
            self.prompt = self.goal_handle = self.done = None
            result.accepted, result.message = outcome.accepted, outcome.message
            if not outcome.accepted:
                self.get_logger().warning(f"configuration {config.config_id} not applied: "
                                          f"{outcome.message}")
                if goal_handle.is_cancel_requested:
                    goal_handle.canceled()
                else:
                    goal_handle.abort()
                return result
            brightness = (np.full(len(outcome.positions), self.fixed_brightness) if fixed
                          else requested.brightness)
            result.applied = conversions.configuration_to_msg(
                LightConfiguration(positions=outcome.positions, brightness=brightness),
                config.config_id, config.step, config.header.stamp)
            self.get_logger().info(f"configuration {config.config_id}: {outcome.message}")
            goal_handle.succeed()
            return result

        def on_poll(self) -> None:
            prompt, done = self.prompt, self.done
            if prompt is None or done is None or done.done():
                return
            now = time.monotonic()
            if self.goal_handle.is_cancel_requested:
                done.set_result(prompt.withdraw("the placer cancelled this request"))
                return
            outcome = prompt.poll(now)
            if outcome is not None:
                done.set_result(outcome)
            elif now - self.last_feedback >= self.feedback_period:
                self.last_feedback = now
                self.goal_handle.publish_feedback(ApplyConfiguration.Feedback(
                    state="waiting for the operator", waited=now - prompt.started))

    return OperatorPromptNode(**node_options)


def main(args=None) -> int:
    from lightplace_ros.nodes._spin import run_node
    return run_node(_make_node, args)


if __name__ == "__main__":
    raise SystemExit(main())
