"""lightplace_msgs is importable, installed where bag tools look, and serializes losslessly."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest
from geometry_msgs.msg import Point, Pose
from rclpy.serialization import deserialize_message, serialize_message

import lightplace_msgs.action as act
import lightplace_msgs.msg as msg

MESSAGES = ["LightConfiguration", "Measurement", "BeliefState", "CellPose", "StepReport",
            "Plan"]


def _config() -> msg.LightConfiguration:
    return msg.LightConfiguration(config_id=3, step=10, positions=[Point(x=0.35, y=1.05)],
                                  brightness=[0.25])


SAMPLES = [
    _config(),
    msg.Measurement(step=4, config_id=1, cell=-1, value=123.5, variance=2.0),
    msg.BeliefState(step=2, free_cells=[0, 5], mean=[1.0, 2.0], std=[0.1, 0.2],
                    covariance=[1.0, 0.5, 0.5, 2.0], measurement_variance=0.01,
                    log_likelihood_desired=-12.5),
    msg.CellPose(step=1, cell=7, pose=Pose()),
    msg.StepReport(step=9, config_id=2, reconfigured=True, log_likelihood=-3.0,
                   placement_objective=41.5, placement_evaluations=800),
    msg.Plan(step=3, cells=[1, 2, 15]),
    act.ApplyConfiguration.Goal(configuration=_config()),
    act.ApplyConfiguration.Result(accepted=True, message="ok", applied=_config()),
    act.ApplyConfiguration.Feedback(state="waiting for the operator", waited=12.5),
    act.GoToCell.Goal(step=5, cell=12),
    act.GoToCell.Result(success=True, cell=12, message="arrived", reason=act.GoToCell.Result.REACHED),
    act.GoToCell.Result(success=False, cell=3, message="bumper: left: stopped",
                        reason=act.GoToCell.Result.BUMPER),
    act.GoToCell.Feedback(distance_remaining=0.35),
]


@pytest.mark.parametrize("sample", SAMPLES, ids=lambda s: type(s).__name__)
def test_round_trip_through_cdr(sample):
    again = deserialize_message(serialize_message(sample), type(sample))
    assert again == sample


def test_interface_definitions_are_installed_for_bag_writers():
    share = Path(sys.prefix) / "share" / "lightplace_msgs"
    for name in MESSAGES:
        assert (share / "msg" / f"{name}.msg").is_file()
        assert (share / "msg" / f"{name}.json").is_file()  # carries the type hash
    assert (share / "action" / "ApplyConfiguration.action").is_file()
    assert (share / "action" / "GoToCell.action").is_file()


def test_the_goal_reason_codes_are_the_action_definitions():
    """core.field.goal_reasons (plain Python, for the survey and the planner) and
    GoToCell.action's constants name the same codes with the same numbers."""
    from lightplace_ros.core.field.goal_reasons import GoalReason
    defined = {name: getattr(act.GoToCell.Result, name) for name in dir(act.GoToCell.Result)
               if name.isupper() and isinstance(getattr(act.GoToCell.Result, name), int)}
    assert defined == {r.name: r.value for r in GoalReason}
