"""Operator placement prompt (field): a person places the lights the placer asks for.

Runs in its own terminal (``lightplace operator --params-file params/field.yaml``; ``ros2
launch`` does not forward stdin) and serves ``apply_configuration``
(lightplace_msgs/ApplyConfiguration) in place of the simulator. For each request it prints an
ASCII map of the grid (obstacles ``#``, robot ``R``, light ``1``..``9``, ``a``.. beyond nine,
``*`` for several lights in one cell), one line per light (position in metres, grid cell and,
when the lights are dimmable, brightness), then waits for one of
- ``y``: every light stands as shown -> accepted, ``applied`` = the request;
- ``m N X Y``: light N really stands at (X, Y) metres (world frame) -> remembered, map redrawn;
  ``applied`` carries the adjusted positions, which the placer publishes and the belief uses;
- ``a``: abort -> accepted = false; the placer pauses the mission.
No answer within ``response_timeout`` seconds, or a closed input, is an abort with a message
saying so. With ``fixed_brightness`` > 0 the lights cannot be dimmed: no brightness is shown and
``applied`` reports every light at that brightness.
The map and parsing are plain functions (no ROS), tested on their own.
"""
from __future__ import annotations

import select
import sys
import time
from dataclasses import dataclass

import numpy as np

from lightplace_ros.core.lighting import LightConfiguration, LightingError
from lightplace_ros.core.world import World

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


def run_prompt(world: World, positions, brightness, robot_cell, timeout: float,
               stdin=None, stdout=None, title: str = "") -> Outcome:
    """The interaction for one request (blocks for at most ``timeout`` seconds overall)."""
    stdin = stdin or sys.stdin
    stdout = stdout or sys.stdout
    positions = np.array(positions, dtype=float).reshape(-1, 2)
    requested = positions.copy()
    shown_brightness = None if brightness is None else np.asarray(brightness, dtype=float)
    deadline = time.monotonic() + timeout

    def say(text: str) -> None:
        stdout.write(text + "\n")
        stdout.flush()

    say(f"\n=== {title} ===" if title else "")
    while True:
        say(render_map(world, positions, robot_cell))
        say(describe_lights(world, positions, shown_brightness))
        say(HELP)
        stdout.write(f"confirm? [y / m N X Y / a] ({max(0.0, deadline - time.monotonic()):.0f} s left): ")
        stdout.flush()
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                say("\ntimeout: no confirmation, the configuration is NOT applied")
                return Outcome(False, requested, f"operator did not confirm within {timeout:g} s")
            ready, _, _ = select.select([stdin], [], [], min(remaining, 1.0))
            if ready:
                break
        line = stdin.readline()
        if not line:
            say("\ninput closed: the configuration is NOT applied")
            return Outcome(False, requested, "operator input closed")
        answer = parse_answer(line, len(positions))
        if answer.kind == "confirm":
            moved = [f"light {_LABELS[i]} moved to ({p[0]:.2f}, {p[1]:.2f})"
                     for i, p in enumerate(positions) if not np.array_equal(p, requested[i])]
            say("confirmed" + (": " + "; ".join(moved) if moved else ""))
            return Outcome(True, positions, "confirmed by the operator"
                           + (": " + "; ".join(moved) if moved else ""))
        if answer.kind == "abort":
            say("aborted: the configuration is NOT applied, the mission pauses")
            return Outcome(False, requested, "aborted by the operator")
        if answer.kind == "invalid":
            say(answer.error)
            continue
        trial = positions.copy()
        trial[answer.light] = (answer.x, answer.y)
        try:
            LightConfiguration(positions=trial[answer.light:answer.light + 1],
                               brightness=np.ones(1)).validate(world)
        except LightingError as exc:
            say(f"not accepted: {exc}")
            continue
        positions = trial
        say(f"light {_LABELS[answer.light]} now at ({answer.x:.2f}, {answer.y:.2f})")


# --- the ROS node --------------------------------------------------------------------------
def _make_node():
    from rclpy.node import Node

    from lightplace_msgs.msg import CellPose
    from lightplace_msgs.srv import ApplyConfiguration

    from lightplace_ros import conversions
    from lightplace_ros.nodes.mission_parameters import declare_double, declare_mission_parameters
    from lightplace_ros.nodes.qos import LATCHED

    class OperatorPromptNode(Node):
        def __init__(self):
            super().__init__("operator")
            settings, scenario = declare_mission_parameters(self)
            self.world = scenario.world
            self.timeout = declare_double(self, "response_timeout", 600.0,
                                          "abort a request not confirmed within this long (s)", 0.0)
            self.fixed_brightness = settings.fixed_brightness   # the placer plans with it too
            self.robot_cell: int | None = None
            self.create_subscription(CellPose, "robot_pose", self.on_pose, LATCHED)
            self.create_service(ApplyConfiguration, "apply_configuration", self.on_apply)
            print(f"operator prompt ready: waiting for light configurations "
                  f"(grid {self.world.nx}x{self.world.ny}, {self.world.spacing} m)", flush=True)

        def on_pose(self, msg) -> None:
            self.robot_cell = msg.cell

        def on_apply(self, request, response):
            config = request.configuration
            requested = conversions.configuration_from_msg(config)
            fixed = self.fixed_brightness > 0
            outcome = run_prompt(
                self.world, requested.positions, None if fixed else requested.brightness,
                self.robot_cell, self.timeout,
                title=f"configuration {config.config_id} (step {config.step}): place "
                      f"{len(requested.positions)} lights")
            response.accepted, response.message = outcome.accepted, outcome.message
            if not outcome.accepted:
                self.get_logger().warning(f"configuration {config.config_id} not applied: "
                                          f"{outcome.message}")
                return response
            brightness = (np.full(len(outcome.positions), self.fixed_brightness) if fixed
                          else requested.brightness)
            response.applied = conversions.configuration_to_msg(
                LightConfiguration(positions=outcome.positions, brightness=brightness),
                config.config_id, config.step, config.header.stamp)
            self.get_logger().info(f"configuration {config.config_id}: {outcome.message}")
            return response

    return OperatorPromptNode()


def main(args=None) -> int:
    from lightplace_ros.nodes._spin import run_node
    return run_node(_make_node, args)


if __name__ == "__main__":
    raise SystemExit(main())
