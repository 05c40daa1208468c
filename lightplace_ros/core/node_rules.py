"""What a node parameter may be, written once as data (issue 36, "fail before the start").

A :class:`Rule` is read by two places that must agree: the node, which declares its
parameter with it (``nodes/_spin.declare(..., rule=)``, ``nodes/mission_parameters
.declare_double(..., rule=)``: the descriptor's ``additional_constraints`` and, for a number,
its range, and the refusal at start), and the CLI, which checks a params file against the same
rule before the graph starts (``cli/field_checks.check_node_values``), so ``on_blocked:
sideways`` or ``baud: 1234`` is one line and exit 2 before a run folder is made instead of a
node that dies after the start.

:data:`RULES` maps a node's name in the field graph (its params-file section) to its ruled
parameters; a value under ``/**`` reaches every node, so it is checked against each node's
rule of that name. A parameter without a rule here keeps the checks its node makes.
Pure: no ROS.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

_KIND_WORDS = {bool: "true or false", int: "a whole number", float: "a number",
               str: "a string"}


@dataclass(frozen=True)
class Rule:
    """The values one parameter may take: its kind (bool, int, float or str) and optionally a
    fixed set (``choices``) or bounds (``low <= value``, ``above < value``, ``value <=
    high``); ``says`` words it for people when the generated words are not enough."""
    kind: type
    choices: tuple = ()
    low: float | None = None
    above: float | None = None
    high: float | None = None
    nonempty: bool = False
    says: str = ""

    @property
    def allowed(self) -> str:
        """The allowed values in words (the descriptor's ``additional_constraints``)."""
        if self.says:
            return self.says
        if self.choices:
            return "one of " + ", ".join(str(c) for c in self.choices)
        bounds = [f">= {self.low:g}" if self.low is not None else "",
                  f"> {self.above:g}" if self.above is not None else "",
                  f"<= {self.high:g}" if self.high is not None else ""]
        bounds = [b for b in bounds if b]
        words = _KIND_WORDS[self.kind] + (" (not empty)" if self.nonempty else "")
        return f"{words} {' and '.join(bounds)}" if bounds else words

    def _of_kind(self, value) -> bool:
        """ROS's typing, as rcl reads a params file: a whole number (``5``) is an integer,
        never a double (the node refuses it where it declared a double)."""
        if self.kind is bool or isinstance(value, bool):
            return isinstance(value, bool) and self.kind is bool
        if self.kind is float:
            return isinstance(value, float) and math.isfinite(value)
        if self.kind is int:        # a ROS integer is 64 bits
            return isinstance(value, int) and -2 ** 63 <= value < 2 ** 63
        return isinstance(value, self.kind)

    def problem(self, value) -> str | None:
        """``must be <allowed>, got <value>`` when ``value`` breaks the rule, else None."""
        if not self._of_kind(value):
            hint = ""
            if self.kind is float and isinstance(value, int) and not isinstance(value, bool):
                hint = (f" written with a decimal point ({value}.0: ROS reads {value} as a "
                        f"whole number, which the node refuses)")
            elif self.kind is float and isinstance(value, float):
                hint = " (finite: not nan or inf)"
            return f"must be {self.allowed}{hint}, got {value!r}"
        ok = ((not self.choices or value in self.choices)
              and (self.low is None or value >= self.low)
              and (self.above is None or value > self.above)
              and (self.high is None or value <= self.high)
              and (not self.nonempty or bool(value.strip())))
        return None if ok else f"must be {self.allowed}, got {value!r}"

    def accepts(self, value) -> bool:
        return self.problem(value) is None

    @property
    def float_range(self) -> tuple[float, float]:
        """The closed range a ROS descriptor can hold (``above`` is then checked by
        :meth:`problem`)."""
        low = self.low if self.low is not None else (self.above if self.above is not None
                                                     else -1e12)
        return float(low), float(self.high if self.high is not None else 1e12)


#: the serial speeds ``serial_lux`` can set (termios has each on Linux)
BAUDS = (9600, 19200, 38400, 57600, 115200, 230400)
#: where the Turtlebot bridge takes the robot's pose from (``core/field/pose_source.SOURCES``)
POSE_SOURCES = ("odom", "amcl_pose", "mocap")
#: a rehearsal's speed-up: the bridge's control loop runs at up to 100 Hz and converges at
#: >= 5 x the time scale (so at most 20); the stand-ins' timers need at least 1e-3
MAX_TIME_SCALE = 20.0
TIME_SCALE = Rule(float, low=1e-3, high=MAX_TIME_SCALE,
                  says=f"a number in 0.001..{MAX_TIME_SCALE:g} (the bridge's control loop keeps "
                       f"up to {MAX_TIME_SCALE:g})")
_SECONDS = Rule(float, above=0.0)
#: a goal's client sends it again when not accepted within this long (``nodes/_goals.py``)
_ACCEPTANCE = Rule(float, low=0.1, says="a number >= 0.1 (s)")
_NON_NEGATIVE = Rule(float, low=0.0)

#: node name in the field graph (its params-file section) -> parameter -> rule
RULES: dict[str, dict[str, Rule]] = {
    "planner": {
        "goal_acceptance_timeout": _ACCEPTANCE,
        "on_blocked": Rule(str, choices=("pause", "avoid"),
                           says="'pause' (a failed goal pauses the mission) or 'avoid' (its "
                                "cell is blocked and the planner plans around it)"),
    },
    "serial_lux": {
        "device": Rule(str, nonempty=True, says="a device path"),
        "baud": Rule(int, choices=BAUDS),
        "silence_timeout": _SECONDS,
        "reopen_period": _SECONDS,
        "reading_variance": _NON_NEGATIVE,
    },
    "turtlebot_bridge": {
        "pose_source": Rule(str, choices=POSE_SOURCES),
        "odom_frame": Rule(str, nonempty=True, says="a frame name"),
        "map_frame": Rule(str, nonempty=True, says="a frame name"),
        "grid_origin_x": Rule(float), "grid_origin_y": Rule(float), "grid_yaw": Rule(float),
        "position_tolerance": _NON_NEGATIVE, "heading_tolerance": _NON_NEGATIVE,
        "drive_heading_limit": _NON_NEGATIVE, "max_linear": _NON_NEGATIVE,
        "max_angular": _NON_NEGATIVE, "min_angular": _NON_NEGATIVE, "k_linear": _NON_NEGATIVE,
        "k_angular": _NON_NEGATIVE, "stall_timeout": _NON_NEGATIVE,
        "stall_distance": _NON_NEGATIVE, "stall_angle": _NON_NEGATIVE,
        "goal_timeout": _NON_NEGATIVE,
        "control_rate_hz": _SECONDS, "odom_timeout": _SECONDS, "pose_wait": _NON_NEGATIVE,
        "backoff_distance": Rule(float, low=0.0, high=1.0),
        "backoff_speed": Rule(float, low=1e-3, high=0.7),
        "battery_warn_v": _NON_NEGATIVE, "battery_critical_v": _NON_NEGATIVE,
        "pose_jump_threshold": _NON_NEGATIVE, "pose_jump_speed": _NON_NEGATIVE,
    },
    "placer": {"goal_acceptance_timeout": _ACCEPTANCE},
    "light_sensor": {
        "saturation": _NON_NEGATIVE,
        "settle_time": Rule(float, low=0.0, high=10.0),
        "buffer_size": Rule(int, low=1),
        "buffer_timeout": _NON_NEGATIVE,
        "measurement_variance": _NON_NEGATIVE,
        "pose_timeout": _NON_NEGATIVE,
        "sensor_intensity_constant": _NON_NEGATIVE,
    },
    "field_survey": {
        "goal_acceptance_timeout": _ACCEPTANCE,
        "survey_budget": Rule(int, low=0, says=">= 0 (0: every cell)"),
        "survey_stride": Rule(int, low=1, says=">= 1 (1: every cell)"),
    },
    "kobuki": {"time_scale": TIME_SCALE},
    "simulated_lux": {
        "time_scale": TIME_SCALE,
        "cycle": Rule(int, low=1, says=">= 1 (the light sensor's buffer_size: its median is "
                                       "then the same whichever lines it took)"),
    },
    "recorder": {
        "chunk_size": Rule(int, low=1),
        "flush_period": _SECONDS,
    },
    "operator": {
        "response_timeout": _NON_NEGATIVE,
        "time_scale": TIME_SCALE,         # the scripted operator's (a rehearsal's)
    },
}


def rule(node: str, name: str) -> Rule:
    """The rule of parameter ``name`` of the field graph's node ``node`` (KeyError if none:
    a node asks only for rules that are here)."""
    return RULES[node][name]


def value_problems(section: str, values: dict) -> list[tuple[str, str, str]]:
    """(node, parameter, problem) for each value of a params-file ``section`` (a node's
    name, or ``/**`` for every node) that a node's rule refuses."""
    nodes = list(RULES) if section.strip("/") in ("**", "") else [section.strip("/")]
    found = []
    for node in nodes:
        for name, value in values.items():
            ruled = RULES.get(node, {}).get(name)
            problem = ruled.problem(value) if ruled is not None else None
            if problem:
                found.append((node, name, problem))
    return found
