"""The mission parameters every graph node declares, with descriptors and validation.

All nodes build the same scenario from the same (level, env_seed, seed), so they agree on the
world without a world topic; the grid parameters are declared too so that a node started with a
params file for another grid stops at start, naming the parameter, instead of computing on a
different world.
"""
from __future__ import annotations

from dataclasses import fields

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType)

from lightplace_ros.core.checkpoint import CheckpointError, load_checkpoint, set_run_id
from lightplace_ros.core.field.pose_source import GridFrame
from lightplace_ros.core.settings import INT32_MAX, MissionError, MissionSettings
from lightplace_ros.core.light.scenario import Scenario, make_scenario
from lightplace_ros.nodes._spin import ParameterError, declare

_DESCRIPTIONS = {
    "level": "task level A, B, C or the path of a level YAML file",
    "env_seed": "environment seed: obstacles, unknown lights and target lights",
    "seed": "run seed: robot start cell and every component's random stream",
    "steps": "number of mission steps (move + sense)",
    "model": "belief model: factor-graph or gp",
    "trigger": "re-configuration trigger: logprob, every, first or last",
    "trigger_param": "Logprob alpha (>= 1) or Every-n period",
    "regime": "study regime: overrides of the level from params/regimes.yaml (default, dim-unknown)",
    "trigger_statistic": "what Logprob watches: exact, authors (sigma_s + sigma_u) or placement (std frozen at the last placement)",
    "placer": "placement optimiser: nelder-mead or improved",
    "planner": "path planner: pomcpow, greedy or random",
    "sensor_noise_std": "simulated sensor noise standard deviation (sensor units)",
    "planner_depth": "planning horizon in moves; 0 = params/planner.yaml's (field: 7)",
    "fixed_brightness": "brightness of lights that cannot be dimmed, in (0, 1]; 0 = dimmable",
    "max_reconfigurations": "re-configurations allowed after the initial placement; 0 = unlimited",
    "min_steps_between_reconfigurations": "steps from one placement to the next at least; "
                                          "0 = any",
}
_INTEGER_MIN = {"env_seed": 0, "seed": 0, "steps": 1}
_DOUBLE_RANGE = {"fixed_brightness": (0.0, 1.0)}
_GRID = (("grid_nx", "cells along x"), ("grid_ny", "cells along y"))
_GRID_FRAME = (("grid_origin_x", "x of the grid's corner in the robot's pose frame (m)"),
               ("grid_origin_y", "y of the grid's corner in the robot's pose frame (m)"),
               ("grid_yaw", "angle of the grid's x axis in the robot's pose frame (rad); world "
                            "point p is at grid_origin + Rot(grid_yaw) p"))


def declare_mission_parameters(node) -> tuple[MissionSettings, Scenario]:
    """Declare the mission parameters on ``node``; return the validated settings and their
    scenario (built here: a listed light inside a seeded obstacle is found only then).

    Raises ParameterError naming the parameter when a value is out of range or inconsistent.
    """
    defaults = MissionSettings()
    values = {}
    for f in fields(MissionSettings):
        default = getattr(defaults, f.name)
        descriptor = ParameterDescriptor(description=_DESCRIPTIONS[f.name], read_only=True)
        if isinstance(default, int):
            descriptor.type = ParameterType.PARAMETER_INTEGER
            descriptor.integer_range = [IntegerRange(from_value=_INTEGER_MIN.get(f.name, 0),
                                                     to_value=INT32_MAX, step=1)]
        elif isinstance(default, float):
            descriptor.type = ParameterType.PARAMETER_DOUBLE
            if f.name in _DOUBLE_RANGE:
                low, high = _DOUBLE_RANGE[f.name]
                descriptor.floating_point_range = [FloatingPointRange(from_value=low,
                                                                      to_value=high)]
        else:
            descriptor.type = ParameterType.PARAMETER_STRING
        values[f.name] = _checked(node, f.name, default, descriptor)
    settings = MissionSettings(**values)
    try:
        settings.validate()
        scenario = make_scenario(settings.level, settings.env_seed, settings.seed,
                                 settings.regime)
    except (MissionError, ValueError) as exc:
        raise ParameterError(str(exc)) from None
    for name, description in _GRID:
        expected = scenario.level.grid[0] if name == "grid_nx" else scenario.level.grid[1]
        value = _checked(node, name, expected, ParameterDescriptor(
            description=f"{description}; must match the level", read_only=True,
            type=ParameterType.PARAMETER_INTEGER))
        if value != expected:
            raise ParameterError(f"parameter '{name}' = {value} does not match level "
                                 f"{scenario.level.name}'s grid ({expected})")
    return settings, scenario


def declare_double(node, name: str, default: float, description: str, low: float = 0.0,
                   high: float = 1e12, *, rule=None) -> float:
    """Declare a bounded double parameter; ParameterError naming it when out of range.
    ``rule`` (a ``core.node_rules.Rule``, the definition the CLI's pre-start checks read too)
    gives the range instead of ``low`` and ``high``, and its words the descriptor's
    ``additional_constraints``."""
    if rule is not None:
        low, high = rule.float_range
    descriptor = ParameterDescriptor(
        description=description, read_only=True, type=ParameterType.PARAMETER_DOUBLE,
        floating_point_range=[FloatingPointRange(from_value=low, to_value=high)],
        additional_constraints=rule.allowed if rule is not None else "")
    value = float(_checked(node, name, float(default), descriptor))
    problem = rule.problem(value) if rule is not None else None
    if problem:
        raise ParameterError(f"parameter '{name}' {problem}")
    return value


def declare_grid_frame(node) -> GridFrame:
    """Declare where the grid sits in the frame of the robot's poses (``grid_origin_x``,
    ``grid_origin_y``, ``grid_yaw``: the Turtlebot bridge's transform) and return it."""
    from lightplace_ros.core.node_rules import rule
    return GridFrame(*(float(declare(node, name, 0.0, description=description,
                                     rule=rule("turtlebot_bridge", name)))
                       for name, description in _GRID_FRAME))


def _checked(node, name, default, descriptor):
    """Declare one parameter; turn rclpy's type/range refusals into a ParameterError."""
    try:
        value = node.declare_parameter(name, default, descriptor).value
    except Exception as exc:  # rclpy raises several exception types for bad overrides
        raise ParameterError(f"parameter '{name}': {exc}") from None
    if isinstance(default, int) and not isinstance(default, bool):
        low = _INTEGER_MIN.get(name, 0)
        if value < low:
            raise ParameterError(f"parameter '{name}' must be >= {low}, got {value}")
    return value


def declare_checkpoint(node) -> tuple[str, dict | None]:
    """Declare ``checkpoint_file`` (where the node saves the state no topic can replay; "" =
    none) and return it with what a previous process saved there, if anything (the caller
    checks that it is of this run). ParameterError when the file exists but is unusable."""
    path = _checked(node, "checkpoint_file", "", ParameterDescriptor(
        description="file the node saves its state to and resumes from after a restart; "
                    "'' = no checkpoint", read_only=True, type=ParameterType.PARAMETER_STRING))
    run_id = _checked(node, "run_id", "", ParameterDescriptor(
        description="the run folder's run id: every checkpoint save carries it and a "
                    "checkpoint of another run is refused; '' = not checked", read_only=True,
        type=ParameterType.PARAMETER_STRING))
    set_run_id(run_id)
    if not path:
        return path, None
    try:
        return path, load_checkpoint(path)
    except CheckpointError as exc:
        raise ParameterError(f"parameter 'checkpoint_file': {exc}") from None
