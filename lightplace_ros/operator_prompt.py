"""Operator placement prompt (field): a person places the lights the placer asks for.

Runs in its own terminal (``lightplace operator --params-file params/field.yaml``; ``ros2
launch`` does not forward stdin) and serves the action ``apply_configuration``
(lightplace_msgs/ApplyConfiguration) in place of the simulator. The prompt is a safety surface:
a person walks the room on what it says.
- For each goal it prints the configuration id, an ASCII map of the grid and one line per light
  (position in metres, grid cell and, when the lights are dimmable, brightness). On the map each
  cell is its ground (``.`` free, ``#`` obstacle, ``R`` robot) followed by the number of the
  light in it (``*`` for several), so a light inside an obstacle shows as ``#2``, never hiding
  the obstacle; its line says INSIDE AN OBSTACLE.
  A map wider than the terminal (a hall: 57x57 cells take 177 characters) is drawn in
  blocks of k x k cells (``:`` a block partly obstacle); the list keeps every light's cell.
- Lights are numbered from 1 everywhere: map, list, answers and error messages.
- Anything typed while no prompt is open is discarded (and said so), and so is anything typed
  before a prompt appears: only an answer typed after the operator saw the prompt counts.
- Answers: ``y ID`` (the configuration id shown; a bare ``y`` is not enough): every light stands
  as shown -> accepted, ``applied`` = the request with any reported moves; ``m N X Y``: light N
  really stands at (X, Y) metres (world frame) -> remembered, map redrawn; ``a``: abort ->
  accepted = false, the goal is aborted and the placer pauses the mission. A light outside the
  workspace or inside an obstacle is refused by ``m`` and cannot be confirmed either: report
  where it really stands, or abort.
- No answer within ``response_timeout`` seconds, or a closed input, is an abort with a message
  saying so. Input closed (end of file) while no request is open ends the prompt with one line
  and exit 1 (``EXIT_INPUT_CLOSED``): nobody could answer the next request. Stopping the prompt (Ctrl-C, SIGTERM) with a prompt open aborts the goal with
  ``ask_again`` set: the placer asks the next prompt started again. While the operator works,
  feedback (state "waiting for the operator", seconds waited) goes out every ``feedback_period``
  seconds. A cancelled goal withdraws the prompt with a line telling the operator not to place
  the lights, and ends canceled (accepted = false).
- A request answered before (a resent copy: same configuration id and step) gets the same answer
  again without a second prompt; a copy of the request on screen shares its answer.
With ``fixed_brightness`` > 0 the lights cannot be dimmed: no brightness is shown and
``applied`` reports every light at that brightness.
The map, the checks and the parsing are plain functions (no ROS).
"""
from __future__ import annotations

import math
import os
import select
import shutil
import signal
import sys
import termios
import time
from dataclasses import dataclass

import numpy as np

from lightplace_ros.core.light.world import World
from lightplace_ros.operator_request import Outcome, Placement, light_problem

__all__ = ["Outcome", "Prompt", "Terminal", "light_problem", "main"]

HELP = ("y ID = every light stands as shown (ID: the configuration id) | m N X Y = light N really "
        "stands at X Y (metres) | a = abort (mission pauses)")


def render_map(world: World, positions: np.ndarray, robot_cell: int | None = None,
               width: int | None = None) -> str:
    """The grid, top row (largest y) first; columns and rows numbered; each cell its ground
    (``.``, ``#``, ``R``) and the number of the light in it (``*``: several). A map wider than
    ``width`` characters (a hall in a terminal: 57x57 cells take 177) is drawn in blocks of
    k x k cells, the smallest k that fits: a block's ground is ``#`` when all its cells are
    obstacles, ``:`` when some are, and it is numbered by its first column and row."""
    k = map_block(world.nx, width)
    bx, by = -(-world.nx // k), -(-world.ny // k)
    ground, labels = [], [["" for _ in range(bx)] for _ in range(by)]
    for br in range(by):
        rows = range(br * k, min((br + 1) * k, world.ny))
        ground.append([])
        for bc in range(bx):
            cells = [world.cell_of(c, r) for r in rows
                     for c in range(bc * k, min((bc + 1) * k, world.nx))]
            free = int(world.free_mask[cells].sum())
            ground[br].append("." if free == len(cells) else "#" if free == 0 else ":")
    if robot_cell is not None and 0 <= robot_cell < world.n_cells:
        c, r = world.col_row(robot_cell)
        ground[r // k][c // k] = "R"
    for number, p in enumerate(np.asarray(positions, dtype=float).reshape(-1, 2), 1):
        if world.in_workspace(p.reshape(1, 2))[0]:
            c, r = world.col_row(world.nearest_cell(p))
            labels[r // k][c // k] = "*" if labels[r // k][c // k] else str(number)
            if world.in_obstacle(p.reshape(1, 2))[0]:
                ground[r // k][c // k] = "#"   # the light's own spot, even where the cell is free
    lines = ["      " + "".join(f"{c:<3d}" for c in range(0, world.nx, k))]
    for br in reversed(range(by)):
        lines.append(f"{br * k:3d}   " + "".join(f"{ground[br][bc]}{labels[br][bc]:<2}"
                                                 for bc in range(bx)).rstrip())
    lines.append("      R robot, # obstacle, .N light N, #N light N INSIDE AN OBSTACLE, "
                 "* several lights in one cell")
    if k > 1:
        lines.append(f"      each mark is a block of {k}x{k} cells (: partly obstacle)")
    return "\n".join(lines)


def map_block(nx: int, width: int | None) -> int:
    """The side k of the blocks of cells one map mark stands for: 1, or the smallest k whose
    map of ``nx`` columns (6 characters of row numbers, 3 a mark) fits in ``width``."""
    k = 1
    while width is not None and k < nx and 6 + 3 * -(-nx // k) > width:
        k += 1
    return k


def describe_lights(world: World, positions: np.ndarray, brightness: np.ndarray | None) -> str:
    out = []
    for number, p in enumerate(np.asarray(positions, dtype=float).reshape(-1, 2), 1):
        c, r = world.col_row(world.nearest_cell(p))
        line = f"  light {number}: x = {p[0]:.2f} m, y = {p[1]:.2f} m (column {c}, row {r})"
        if brightness is not None:
            line += f", brightness {100 * brightness[number - 1]:.0f} %"
        problem = light_problem(world, p)
        if problem:
            line += f"  <- {problem.upper()}: cannot stand there"
        out.append(line)
    return "\n".join(out)


@dataclass(frozen=True)
class Answer:
    kind: str                 # "confirm", "move", "abort", "invalid"
    light: int = 0            # 1-based, for "move"
    x: float = 0.0
    y: float = 0.0
    error: str = ""


def parse_answer(line: str, n_lights: int, config_id: int) -> Answer:
    """One typed line; confirming names the configuration shown (``y 3``)."""
    words = line.strip().lower().split()
    if not words:
        return Answer("invalid", error=f"type y {config_id}, m N X Y or a")
    if words[0] in ("y", "yes", "ok", "confirm"):
        if words[1:] == [str(config_id)]:
            return Answer("confirm")
        return Answer("invalid", error=f"not confirmed: type y {config_id} (the configuration "
                                       f"id shown) to confirm")
    if words[0] in ("a", "abort", "q", "quit"):
        return Answer("abort")
    if words[0] in ("m", "move"):
        numbers = [str(n) for n in range(1, n_lights + 1)]
        if len(words) != 4 or words[1] not in numbers:
            return Answer("invalid", error=f"usage: m N X Y with N one of {', '.join(numbers)} "
                                           f"and X Y in metres")
        try:
            x, y = float(words[2]), float(words[3])
        except ValueError:
            x = y = math.nan
        if not (math.isfinite(x) and math.isfinite(y)):
            return Answer("invalid", error=f"X and Y must be finite numbers (metres), got "
                                           f"{' '.join(words[2:])}")
        return Answer("move", int(words[1]), x, y)
    return Answer("invalid", error=f"unknown answer {line.strip()!r}; {HELP}")


class Terminal:
    """The operator's input, read without blocking."""

    def __init__(self, stdin=None):
        self.stdin = stdin or sys.stdin
        self.closed = False

    def read(self) -> str:
        """What was typed since the last read ('' if nothing); sets ``closed`` at end of input."""
        data = ""
        while not self.closed and select.select([self.stdin], [], [], 0)[0]:
            chunk = os.read(self.stdin.fileno(), 4096).decode(errors="replace")
            if not chunk:
                self.closed = True
            data += chunk
        return data

    def discard(self) -> str:
        """Throw away everything typed so far, a line not finished with Enter included."""
        if not self.closed and os.isatty(self.stdin.fileno()):
            termios.tcflush(self.stdin.fileno(), termios.TCIFLUSH)
        return self.read()


class Prompt:
    """The interaction for one request in a terminal, driven by its caller: the constructor
    discards earlier input and shows the request, each ``poll`` handles what the operator typed
    since the last one (never blocks) and returns the :class:`Outcome` once there is one;
    ``withdraw`` and ``stop`` end it early (a cancelled request, the prompt being stopped)."""

    def __init__(self, placement: Placement, robot_cell=None, terminal: Terminal | None = None,
                 stdout=None, title: str = ""):
        self.placement = placement
        self.world = placement.world
        self.terminal = terminal or Terminal()
        self.stdout = stdout or sys.stdout
        self.robot_cell = robot_cell
        self._pending = ""
        self.terminal.discard()
        self._say(f"\n=== {title} ===" if title else "")
        self._show(placement.started)

    def _say(self, text: str) -> None:
        self.stdout.write(text + "\n")
        self.stdout.flush()

    def _show(self, now: float) -> None:
        pl = self.placement
        self._say(render_map(self.world, pl.positions, self.robot_cell,
                             shutil.get_terminal_size().columns))
        self._say(describe_lights(self.world, pl.positions, pl.brightness))
        self._say(HELP)
        self.stdout.write(f"confirm configuration {pl.config_id}? [y {pl.config_id} / "
                          f"m N X Y / a] ({max(0.0, pl.deadline - now):.0f} s left): ")
        self.stdout.flush()

    def poll(self, now: float | None = None) -> Outcome | None:
        now = time.monotonic() if now is None else now
        self._pending += self.terminal.read()
        while "\n" in self._pending:
            line, self._pending = self._pending.split("\n", 1)
            outcome = self._answer(line, now)
            if outcome is not None:
                return outcome
        if self.terminal.closed:
            self._say("\ninput closed: the configuration is NOT applied")
            return Outcome(False, self.placement.requested, "operator input closed")
        outcome = self.placement.timed_out(now)
        if outcome is not None:
            self._say("\ntimeout: no confirmation, the configuration is NOT applied")
        return outcome

    def withdraw(self, reason: str) -> Outcome:
        self._say(f"\nwithdrawn: {reason}; do NOT place these lights (the configuration is "
                  f"NOT applied)")
        return self.placement.withdraw(reason)

    def stop(self, reason: str) -> Outcome:
        """The prompt itself is stopped before an answer: the placer may ask again."""
        self._say(f"\nstopped ({reason}): configuration {self.placement.config_id} is NOT "
                  f"applied; the placer asks again when a prompt is back")
        return self.placement.stop(reason)

    def _answer(self, line: str, now: float) -> Outcome | None:
        pl = self.placement
        answer = parse_answer(line, len(pl.positions), pl.config_id)
        if answer.kind == "confirm":
            problems = pl.problems()
            if problems:
                self._say(f"cannot confirm: {'; '.join(problems)}. Report where it really "
                          f"stands (m N X Y) or abort (a)")
                self._show(now)
                return None
            outcome = pl.confirm()
            self._say("confirmed" + outcome.message[len("confirmed by the operator"):])
            return outcome
        if answer.kind == "abort":
            self._say("aborted: the configuration is NOT applied, the mission pauses")
            return pl.abort()
        if answer.kind == "invalid":
            self._say(answer.error)
        else:
            refused = pl.move(answer.light, answer.x, answer.y)
            self._say(refused or f"light {answer.light} now at ({answer.x:.2f}, {answer.y:.2f})")
        self._show(now)
        return None


class TerminalFront:
    """The terminal as the operator node's front end: one :class:`Prompt` per request; input
    typed while none is open is discarded, and said so."""

    def __init__(self, terminal: Terminal | None = None):
        self.terminal = terminal or Terminal()

    def open(self, placement: Placement, robot_cell, title: str) -> Prompt:
        return Prompt(placement, robot_cell, self.terminal, title=title)

    def idle(self) -> None:
        ignored = self.terminal.read().strip()
        if ignored:
            print(f"no configuration to confirm now: ignored {ignored!r}", flush=True)
        if self.terminal.closed:   # nobody can answer a request any more
            from lightplace_ros.nodes._spin import NodeFinished
            raise NodeFinished(EXIT_INPUT_CLOSED, INPUT_CLOSED)


#: the prompt's input (stdin) at its end, no request open: nobody can answer one any more, so
#: the prompt exits with this code (a runtime failure: the command started but cannot go on)
EXIT_INPUT_CLOSED = 1
INPUT_CLOSED = ("the input (stdin) is closed: nobody can answer a light request here; run "
                "lightplace operator in a terminal, or with --web")


# --- the ROS node --------------------------------------------------------------------------
POLL_PERIOD_S = 0.1     # how often the node reads the terminal, checks cancel and the timeout
DISCOVERY_S = 1.0       # how long a starting operator looks for another one's action server
#: the signals that stopped the node (``lightplace operator`` exits 128 + the first)
STOP_SIGNALS: list[int] = []


def record_stop_signals() -> None:
    """Note in STOP_SIGNALS each SIGINT/SIGTERM, then pass it to the handler already set
    (``run_node``'s, which stops the node)."""
    for signum in (signal.SIGINT, signal.SIGTERM):
        handler = signal.getsignal(signum)
        if callable(handler):
            signal.signal(signum, lambda number, frame, h=handler: (STOP_SIGNALS.append(number),
                                                                    h(number, frame)))


def another_operator(node) -> bool:
    """Whether an ``apply_configuration`` action server already runs in the graph (looked for
    during DISCOVERY_S)."""
    status = node.resolve_topic_name("apply_configuration") + "/_action/status"
    deadline = time.monotonic() + DISCOVERY_S
    while True:
        if node.count_publishers(status):   # every action server publishes its goals' status
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.05)


def _make_node(front_factory=None, **node_options):
    """The operator node; ``front_factory(node)`` gives its front end (default: this
    terminal, :class:`TerminalFront`; the operator page: ``operator_web.server.WebFront``)."""
    from rclpy.action import ActionServer, CancelResponse, GoalResponse
    from rclpy.node import Node
    from rclpy.task import Future

    from lightplace_msgs.action import ApplyConfiguration
    from lightplace_msgs.msg import CellPose

    from lightplace_ros import conversions
    from lightplace_ros.core.light.lighting import LightConfiguration
    from lightplace_ros.core.node_rules import rule
    from lightplace_ros.nodes.mission_parameters import declare_double, declare_mission_parameters
    from lightplace_ros.nodes.qos import LATCHED
    from lightplace_ros.nodes._goals import RESULT_TIMEOUT_S
    from lightplace_ros.nodes._spin import NodeFinished

    class OperatorPromptNode(Node):
        def __init__(self, **node_options):
            super().__init__("operator", **node_options)
            settings, scenario = declare_mission_parameters(self)
            self.world = scenario.world
            self.timeout = declare_double(self, "response_timeout", 600.0,
                                          "abort a request not confirmed within this long (s)",
                                          rule=rule("operator", "response_timeout"))
            self.feedback_period = declare_double(
                self, "feedback_period", 1.0, "publish action feedback this often while the "
                "operator works (s)", POLL_PERIOD_S)
            self.fixed_brightness = settings.fixed_brightness   # the placer plans with it too
            self.robot_cell: int | None = None
            self.prompt: Prompt | None = None
            self.prompt_key: tuple[int, int] | None = None    # (config id, step) on screen
            self.goal_handle = None
            self.done: Future | None = None       # the outcome of the prompt on screen
            self.answered: dict[tuple[int, int], ApplyConfiguration.Result] = {}
            self.stopping = False
            self.replied = Future()               # done once a stopped prompt's goal ended
            self.last_feedback = 0.0
            self.create_subscription(CellPose, "robot_pose", self.on_pose, LATCHED)
            record_stop_signals()
            if another_operator(self):
                raise NodeFinished(1, f"another operator already serves "
                                      f"{self.resolve_topic_name('apply_configuration')}; stop "
                                      f"it first (one operator at a time)")
            self.front = (front_factory or (lambda _node: TerminalFront()))(self)
            self._action = ActionServer(self, ApplyConfiguration, "apply_configuration",
                                        self.on_goal, goal_callback=self.on_goal_request,
                                        cancel_callback=self.on_cancel,
                                        result_timeout=RESULT_TIMEOUT_S)
            self.create_timer(POLL_PERIOD_S, self.on_poll)
            print(f"operator prompt ready: waiting for light configurations "
                  f"(grid {self.world.nx}x{self.world.ny}, {self.world.spacing} m)", flush=True)

        def on_pose(self, msg) -> None:
            self.robot_cell = msg.cell

        async def on_goal_request(self, _goal) -> GoalResponse:
            if self.stopping:   # no answer: the placer sends it again to the next prompt
                await Future()
            return GoalResponse.ACCEPT

        @staticmethod
        def on_cancel(_goal_handle) -> CancelResponse:
            return CancelResponse.ACCEPT     # on_poll withdraws the prompt

        async def on_goal(self, goal_handle):
            config = goal_handle.request.configuration
            key = (config.config_id, config.step)
            if key in self.answered:   # a resent copy of a request answered already
                goal_handle.succeed()
                return self.answered[key]
            result = ApplyConfiguration.Result()
            try:
                requested = conversions.configuration_from_msg(config)
                if self.prompt is not None and key != self.prompt_key:
                    raise ValueError("the operator is still placing another configuration")
            except ValueError as exc:
                result.message = f"configuration {config.config_id} refused: {exc}"
                self.get_logger().error(result.message)
                goal_handle.abort()
                return result
            fixed = self.fixed_brightness > 0
            if self.prompt is None:
                self.goal_handle, self.done, self.prompt_key = goal_handle, Future(), key
                placement = Placement(self.world, requested.positions,
                                      None if fixed else requested.brightness, config.config_id,
                                      config.step, self.timeout, time.monotonic())
                self.prompt = self.front.open(
                    placement, self.robot_cell,
                    title=f"configuration {config.config_id} (step {config.step}): place "
                          f"{len(requested.positions)} lights")
                self.last_feedback = placement.started
            outcome = await self.done   # a copy of the request on screen shares its answer
            self.prompt = self.goal_handle = self.prompt_key = None
            result.accepted, result.message = outcome.accepted, outcome.message
            result.ask_again = outcome.ask_again
            if not outcome.accepted:
                self.get_logger().warning(f"configuration {config.config_id} not applied: "
                                          f"{outcome.message}")
                if goal_handle.is_cancel_requested:
                    goal_handle.canceled()
                else:
                    goal_handle.abort()
                if self.stopping and not self.replied.done():
                    self.replied.set_result(True)   # run_node sends the result before exiting
                return result
            brightness = (np.full(len(outcome.positions), self.fixed_brightness) if fixed
                          else requested.brightness)
            result.applied = conversions.configuration_to_msg(
                LightConfiguration(positions=outcome.positions, brightness=brightness),
                config.config_id, config.step, config.header.stamp)
            self.answered[key] = result
            self.get_logger().info(f"configuration {config.config_id}: {outcome.message}")
            goal_handle.succeed()
            return result

        def on_shutdown(self) -> list:
            """Asked to stop (run_node): end an open prompt's goal aborted, ``ask_again``."""
            self.stopping = True
            if self.done is None or self.done.done():
                return []
            self.done.set_result(self.prompt.stop("the operator prompt was stopped"))
            return [self.replied]

        def on_poll(self) -> None:
            prompt, done = self.prompt, self.done
            if prompt is None or done is None or done.done():
                self.front.idle()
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
                    state="waiting for the operator", waited=now - prompt.placement.started))

    return OperatorPromptNode(**node_options)


def main(args=None) -> int:
    from lightplace_ros.nodes._spin import run_node
    return run_node(_make_node, args)


if __name__ == "__main__":
    raise SystemExit(main())
