"""The Turtlebot bridge's safety (issue 27) against the Kobuki stand-in: a bump, a cliff and
a wheel drop mid-goal stop the robot within a control tick, abort the goal with the reason,
mark the cell blocked and show on /diagnostics; goals are refused while a cliff or a drop
lasts; a low battery warns, a critical one refuses the next goal."""
from __future__ import annotations

import pytest

from lightplace_ros.core.field import kobuki_model
from lightplace_ros.core.field.safety import Hazards, behind_is_free

from bridge_helpers import ORIGIN, WORLD, BridgeProbe, bridge, standin

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import Twist  # noqa: E402
from kobuki_ros_interfaces.msg import BumperEvent  # noqa: E402
from lightplace_msgs.action import GoToCell  # noqa: E402

from field_helpers import START_TIMEOUT, goal_outcome, launcher  # noqa: E402

pytestmark = pytest.mark.timeout(120)
ERROR, WARN = b"\x02", b"\x01"
ROW = [1, 2, 3, 4, 5]        # free cells of the field world's bottom row, all moves clear


def test_hazards_name_and_latch_events():
    hazards = Hazards()
    assert hazards.on_bumper(1, True) == "bumper: centre" and hazards.on_bumper(1, False) is None
    assert hazards.on_cliff(0, True) == "cliff: left" and hazards.refusal() == "cliff: left"
    assert hazards.on_wheel_drop(1, True) == "wheel drop: right"
    assert hazards.refusal() == "wheel drop: right; cliff: left"
    hazards.on_cliff(0, False), hazards.on_wheel_drop(1, False)
    assert hazards.refusal() is None
    x, y = WORLD.cell_centres[ROW[0]]
    assert behind_is_free(WORLD, x, y, 0.0, 0.05)               # cell 0 behind is free
    assert not behind_is_free(WORLD, x, y, 0.0, 0.05, blocked={0})
    x, y = WORLD.cell_centres[0]
    assert not behind_is_free(WORLD, x, y, 0.0, 0.05)           # the wall behind cell 0


def test_bumper_geometry():
    box = [(1.0, -0.1, 1.2, 0.1)]
    assert kobuki_model.pressed_bumper(1.0 - 0.17, 0.0, 0.0, box) == kobuki_model.CENTRE
    assert kobuki_model.pressed_bumper(0.9, -0.12, 0.8, box) == kobuki_model.RIGHT
    assert kobuki_model.pressed_bumper(0.9, 0.12, -0.8, box) == kobuki_model.LEFT
    assert kobuki_model.pressed_bumper(1.0 - 0.17, 0.0, 3.1, box) is None    # behind it
    assert kobuki_model.pressed_bumper(0.5, 0.0, 0.0, box) is None


def _box_on(cell: int, size: float = 0.1) -> list[float]:
    """A box the map does not know, on ``cell``'s centre, in the stand-in's (odom) frame."""
    x, y = WORLD.cell_centres[cell] + ORIGIN
    return [float(v) for v in (x - size / 2, y - size / 2, x + size / 2, y + size / 2)]


def test_a_bump_stops_within_a_tick_backs_off_and_blocks_the_cell(ros_isolation):
    bumps = []
    specs = [standin(ROW[1], boxes=_box_on(ROW[3]), time_scale=1.0),
             bridge(ros_isolation, max_linear=0.3)]
    with launcher(ros_isolation, specs, "bump") as run:
        p = BridgeProbe("probe_bump")
        try:
            p.node.create_subscription(BumperEvent, "events/bumper", lambda m: bumps.append(
                (m.state, len(p.commands))), 100)
            p.spin_until(lambda: p.poses, START_TIMEOUT, "step-0 pose", [run])
            result = p.goal(1, ROW[4], [run])
            assert not result.success
            assert result.message.startswith(f"bumper: centre: stopped; cell {ROW[3]} marked "
                                             "blocked; backed off 0.0"), result.message
            assert result.reason == GoToCell.Result.BUMPER
            # the probe sees the event and the commands in either order: at most one forward
            # command after the event, then a zero Twist, then only the back-off
            pressed_at = next(n for state, n in bumps if state == BumperEvent.PRESSED)
            last_forward = max(i for i, t in enumerate(p.commands) if t.linear.x > 0)
            assert last_forward <= pressed_at
            assert p.commands[last_forward + 1] == Twist()
            assert any(t.linear.x < 0 for t in p.commands[last_forward + 1:])   # backing off
            p.spin_until(lambda: bumps[-1][0] == BumperEvent.RELEASED, 10.0, "released", [run])
            p.spin_until(lambda: p.status_with("bumper: centre"), 10.0, "diagnostics", [run])
            assert p.status_with("bumper: centre").level == ERROR
            refused = p.goal(2, ROW[3], [run])
            assert refused.message == (f"cell {ROW[3]} is blocked (the robot was stopped "
                                       "driving into it)")
            assert refused.reason == GoToCell.Result.NOT_FREE
            assert "Traceback" not in run.stderr("turtlebot_bridge")
        finally:
            p.close()


def _moving(p: BridgeProbe, watch) -> None:
    seen = len(p.commands)
    p.spin_until(lambda: any(t.linear.x > 0 for t in p.commands[seen:]), 20.0,
                 "the robot driving", watch)


@pytest.mark.parametrize("hazard, clear, reason", [("cliff left", "floor left", "cliff: left"),
                                                   ("drop right", "raise right",
                                                    "wheel drop: right")])
def test_a_cliff_or_wheel_drop_stops_aborts_and_refuses_goals_until_clear(
        ros_isolation, hazard, clear, reason):
    with launcher(ros_isolation, [standin(ROW[0], time_scale=1.0), bridge(ros_isolation)],
                  "hazard") as run:
        p = BridgeProbe("probe_hazard")
        try:
            p.spin_until(lambda: p.poses, START_TIMEOUT, "step-0 pose", [run])
            handle = p.send(1, ROW[4], [run])
            _moving(p, [run])
            p.trigger(hazard, [run])
            result = goal_outcome(p, handle, 20.0, "the aborted goal", [run])[1]
            assert not result.success
            assert result.message.startswith(f"{reason}: stopped; cell "), result.message
            assert "backed off" not in result.message            # only after a bump
            code = GoToCell.Result.CLIFF if reason.startswith("cliff") else GoToCell.Result.WHEEL_DROP
            assert result.reason == code
            seen = len(p.commands)
            p.spin_until(lambda: p.status_with(f"{reason}: no goals"), 10.0, "ERROR", [run])
            assert p.status_with(reason).level == ERROR
            assert p.commands[-1].linear.x == 0.0
            refused = p.goal(2, ROW[0], [run])
            assert refused.message == f"{reason}: the base is not safe to drive"
            assert refused.reason == code
            assert not any(t.linear.x != 0 for t in p.commands[seen:])
            p.trigger(clear, [run])
            p.spin_until(lambda: "no goals" not in p.statuses[-1].message, 10.0,
                         "the hazard cleared", [run])
            assert p.goal(3, ROW[0], [run]).success
        finally:
            p.close()


def test_low_battery_warns_and_critical_refuses_the_next_goal(ros_isolation):
    with launcher(ros_isolation, [standin(ROW[0]), bridge(ros_isolation)], "battery") as run:
        p = BridgeProbe("probe_battery")
        try:
            p.spin_until(lambda: p.poses, START_TIMEOUT, "step-0 pose", [run])
            p.trigger("battery 13.8", [run])
            p.spin_until(lambda: p.status_with("battery low: 13.8 V"), 10.0, "WARN", [run])
            assert p.status_with("battery low").level == WARN
            assert p.goal(1, ROW[1], [run]).success                 # low: still drives
            p.trigger("battery 13.0", [run])
            p.spin_until(lambda: p.status_with("battery critical: 13.0 V"), 10.0, "ERROR", [run])
            assert p.status_with("battery critical").level == ERROR
            refused = p.goal(2, ROW[2], [run])
            assert refused.message == "battery critical: 13.0 V < 13.2 V: charge the base"
            assert refused.reason == GoToCell.Result.REJECTED
        finally:
            p.close()
