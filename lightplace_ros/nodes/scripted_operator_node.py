"""Scripted operator of rehearsals and tests: answers ``apply_configuration`` like the prompt.

Serves the action ``apply_configuration`` (lightplace_msgs/ApplyConfiguration) in place of the
operator prompt (``operator_prompt.py``), with a script instead of a person:
- a request is confirmed as requested (``applied`` = the request) ``delay`` / ``time_scale``
  seconds after it came; meanwhile feedback (state "waiting for the operator (scripted)",
  ``waited`` in rehearsal seconds) goes out every ``feedback_period`` / ``time_scale`` seconds;
- a light outside the workspace or inside an obstacle is refused at once (aborted, the reason
  in the result's message), by the prompt's own rule (``operator_prompt.light_problem``);
- the first request of each config id listed in ``abort_once`` is aborted after the delay,
  "aborted by the operator (scripted)", ``ask_again`` false (the placer pauses the mission);
  a later request of that config id is confirmed;
- a request answered before with a confirmation (same config id and step: the placer asks
  again after a restart) gets the same answer at once; a copy of the request being answered
  shares its answer; another request meanwhile is refused (one configuration at a time);
- a cancelled goal ends canceled ("withdrawn: the placer cancelled this request").
One log line per request received and per answer.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.action import ActionServer, CancelResponse
from rclpy.node import Node
from rclpy.task import Future

from lightplace_msgs.action import ApplyConfiguration

from lightplace_ros import conversions
from lightplace_ros.core.node_rules import rule
from lightplace_ros.nodes._goals import RESULT_TIMEOUT_S
from lightplace_ros.nodes._spin import ParameterError, run_node
from lightplace_ros.nodes.mission_parameters import declare_double, declare_mission_parameters
from lightplace_ros.operator_request import light_problem

STATE = "waiting for the operator (scripted)"
ABORTED = "aborted by the operator (scripted)"
CONFIRMED = "confirmed by the operator (scripted)"
WITHDRAWN = "withdrawn: the placer cancelled this request"
POLL_PERIOD_S = 0.02


@dataclass
class _Open:
    """The request being answered: its key, when it came, and each copy's (goal, future)."""
    key: tuple[int, int]
    started: float
    last_feedback: float
    waiting: list = field(default_factory=list)


class ScriptedOperatorNode(Node):
    def __init__(self, **node_options):
        super().__init__("operator", **node_options)
        _, scenario = declare_mission_parameters(self)
        self.world = scenario.world
        self.delay = declare_double(self, "delay", 2.0, "seconds the operator takes to "
                                    "confirm (rehearsal seconds)")
        self.feedback_period = declare_double(self, "feedback_period", 1.0, "feedback this "
                                              "often while answering (rehearsal seconds)", 1e-3)
        self.time_scale = declare_double(self, "time_scale", 1.0, "rehearsal speed-up",
                                         rule=rule("operator", "time_scale"))
        # the prompt's section of a field params file (it stands in for the prompt): declared
        # so that it is no misspelt parameter; the scripted answer comes before it runs out
        declare_double(self, "response_timeout", 600.0, "the prompt's (unused here: the "
                       "scripted operator answers after delay)")
        self.abort_once = set(self._declare_ids())
        self.answered: dict[tuple[int, int], ApplyConfiguration.Result] = {}
        self.open: _Open | None = None
        self._action = ActionServer(self, ApplyConfiguration, "apply_configuration",
                                    self.on_goal, cancel_callback=self.on_cancel,
                                    result_timeout=RESULT_TIMEOUT_S)
        self.create_timer(POLL_PERIOD_S, self.on_poll)
        self.get_logger().info(f"scripted operator: confirms after {self.delay:g} s "
                               f"(time scale {self.time_scale:g}), aborts the first request "
                               f"of configurations {sorted(self.abort_once) or 'none'}")

    def _declare_ids(self) -> list[int]:
        value = self.declare_parameter("abort_once", [], ParameterDescriptor(
            description="config ids whose first request is aborted", dynamic_typing=True,
            read_only=True)).value
        if not isinstance(value, list) or not all(type(v) is int and v >= 0 for v in value):
            raise ParameterError(f"abort_once must be a list of config ids (integers >= 0), "
                                 f"got {value!r}")
        return value

    @staticmethod
    def on_cancel(_goal_handle) -> CancelResponse:
        return CancelResponse.ACCEPT     # on_poll ends the goal canceled

    async def on_goal(self, goal_handle):
        config = goal_handle.request.configuration
        key = (config.config_id, config.step)
        self.get_logger().info(f"request for configuration {config.config_id} of step "
                               f"{config.step} ({len(config.positions)} lights)")
        if key in self.answered:
            return self._answer(goal_handle, self.answered[key], "answered again")
        result = ApplyConfiguration.Result()
        try:
            requested = conversions.configuration_from_msg(config)
        except ValueError as exc:
            result.message = f"configuration {config.config_id} refused: {exc}"
            return self._answer(goal_handle, result)
        problems = [f"light {n} {light_problem(self.world, p)}"
                    for n, p in enumerate(requested.positions, 1) if light_problem(self.world, p)]
        if self.open is not None and self.open.key != key:
            problems.append(f"the operator is still placing configuration {self.open.key[0]}")
        if problems:
            result.message = f"configuration {config.config_id} refused: {'; '.join(problems)}"
            return self._answer(goal_handle, result)
        if self.open is None:
            now = time.monotonic()
            self.open = _Open(key, now, now)
        done = Future()
        self.open.waiting.append((goal_handle, done))
        result = await done
        if result is None:
            result = ApplyConfiguration.Result(message=WITHDRAWN)
        return self._answer(goal_handle, result)

    def on_poll(self) -> None:
        request = self.open
        if request is None:
            return
        for handle, done in [w for w in request.waiting if w[0].is_cancel_requested]:
            request.waiting.remove((handle, done))
            done.set_result(None)
        now = time.monotonic()
        if not request.waiting:
            self.open = None
        elif (now - request.started) * self.time_scale >= self.delay:
            self.open = None
            result = self._decide(request.waiting[0][0].request.configuration)
            for _, done in request.waiting:
                done.set_result(result)
        elif (now - request.last_feedback) * self.time_scale >= self.feedback_period:
            request.last_feedback = now
            feedback = ApplyConfiguration.Feedback(
                state=STATE, waited=(now - request.started) * self.time_scale)
            for handle, _ in request.waiting:
                handle.publish_feedback(feedback)

    def _decide(self, config) -> ApplyConfiguration.Result:
        if config.config_id in self.abort_once:
            self.abort_once.discard(config.config_id)
            return ApplyConfiguration.Result(message=ABORTED)
        result = ApplyConfiguration.Result(accepted=True, message=CONFIRMED, applied=config)
        self.answered[(config.config_id, config.step)] = result
        return result

    def _answer(self, goal_handle, result, how: str = "") -> ApplyConfiguration.Result:
        config = goal_handle.request.configuration
        what = f"configuration {config.config_id} of step {config.step}"
        if result.accepted:
            goal_handle.succeed()
        elif goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        line = f"answer: {what} " + ("applied" if result.accepted else "not applied") + \
            f": {result.message}" + (f" ({how})" if how else "")
        if result.accepted:   # one call site per severity (rclpy refuses a change)
            self.get_logger().info(line)
        else:
            self.get_logger().warning(line)
        return result


def main(args=None):
    return run_node(ScriptedOperatorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
