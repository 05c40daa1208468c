"""The Turtlebot bridge's pose sources and frames (issue 27): a mission with each source on
the stand-in (odometry, AMCL's map pose, motion capture), a pose jump mid-goal stops it, a pose
gap (the driver restarted) only pauses it, and /tf_static carries the grid's transform, read
back by an independent subscriber."""
from __future__ import annotations

import math
import signal
from dataclasses import replace

import numpy as np
import pytest

from lightplace_ros.core.field.pose_source import GridFrame, JumpDetector

from bridge_helpers import ORIGIN, SCENARIO, WORLD, BridgeProbe, bridge, standin

rclpy = pytest.importorskip("rclpy")

from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from rclpy.time import Time  # noqa: E402
from geometry_msgs.msg import Twist  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402
from lightplace_msgs.action import GoToCell  # noqa: E402

from field_helpers import START_TIMEOUT, goal_outcome, launcher  # noqa: E402

pytestmark = pytest.mark.timeout(120)


def test_grid_frame_and_jumps():
    frame = GridFrame(1.0, -0.5, math.pi / 2)
    x, y, yaw = frame.to_grid(1.0, 0.5, math.pi / 2)     # 1 m along the frame's y = grid x
    assert np.allclose((x, y, yaw), (1.0, 0.0, 0.0))
    assert np.allclose(frame.from_grid(x, y), (1.0, 0.5))
    jumps = JumpDetector(0.3, 0.7)
    assert jumps.update(0.0, 0.0, 0.0) is None
    assert jumps.update(0.01, 0.0, 0.02) is None        # driving
    assert jumps.update(0.5, 0.0, 1.0) is None          # far but slow enough (a late pose)
    assert jumps.update(2.0, 0.0, 1.02) == pytest.approx(1.5)


# a jump for each source: a driver restart resets odometry; AMCL or mocap relocalise
JUMPS = {"odom": "odom_reset", "amcl_pose": "jump 1.0 0.5", "mocap": "jump 1.0 0.5"}


@pytest.mark.parametrize("source", sorted(JUMPS))
def test_a_mission_with_each_pose_source_and_a_jump_stops_it(ros_isolation, source):
    """The stand-in publishes amcl_pose every 2 s only, as AMCL does: the bridge drives on
    odometry corrected by it, and a relocalisation jump still stops the goal."""
    start = SCENARIO.start_cell
    route = [start, WORLD.move_graph[start][0]]
    route.append(next(c for c in WORLD.move_graph[route[1]] if c != start))
    frame = "odom" if source == "odom" else "map"
    specs = [standin(start, publish_map_pose=True),
             bridge(ros_isolation, pose_source=source)]
    transforms = []
    with launcher(ros_isolation, specs, source) as run:
        p = BridgeProbe(f"probe_{source}")
        try:
            p.node.create_subscription(TFMessage, "/tf_static", lambda m: transforms.extend(
                m.transforms), QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL))
            p.spin_until(lambda: p.poses, START_TIMEOUT, "step-0 pose", [run])
            assert p.poses[0].cell == start
            for step, cell in enumerate(route[1:], start=1):
                result = p.goal(step, cell, [run])
                assert result.success and result.cell == cell, result.message
            p.spin_until(lambda: len(p.poses) == len(route), 10.0, "arrival poses", [run])
            assert [m.cell for m in p.poses] == route
            p.spin_until(lambda: transforms, 10.0, "/tf_static", [run])
            t = transforms[-1]
            assert (t.header.frame_id, t.child_frame_id) == (frame, "grid")
            assert (t.transform.translation.x, t.transform.translation.y) == ORIGIN
            assert (t.transform.rotation.z, t.transform.rotation.w) == (0.0, 1.0)
            handle = p.send(len(route), route[0], [run])
            seen = len(p.commands)
            p.spin_until(lambda: any(c.linear.x or c.angular.z for c in p.commands[seen:]),
                         20.0, "the robot moving", [run])
            p.trigger(JUMPS[source], [run])
            result = goal_outcome(p, handle, 20.0, "the aborted goal", [run])[1]
            assert not result.success
            assert result.message.startswith("pose jumped "), result.message
            assert "driver restart or relocalisation?" in result.message
            assert result.reason == GoToCell.Result.POSE_JUMP
            if source == "mocap":
                assert result.message.startswith(f"pose jumped {math.hypot(1.0, 0.5):.2f} m")
            elif source == "amcl_pose":   # corrected odometry: the robot moved meanwhile
                jumped = float(result.message.split()[2])
                assert jumped == pytest.approx(math.hypot(1.0, 0.5), abs=0.15)
            p.spin_until(lambda: p.status_with("pose jumped"), 10.0, "ERROR status", [run])
            assert p.status_with("pose jumped").level == b"\x02"
            assert p.commands[-1].linear.x == 0.0 and p.commands[-1].angular.z == 0.0
        finally:
            p.close()


def test_a_pose_gap_stops_the_robot_and_the_goal_drives_on_when_the_driver_is_back(
        ros_isolation, tmp_path):
    """The Kobuki driver dies mid-goal and is restarted (odometry stops for a few seconds):
    the bridge stops the robot, says on /diagnostics that it waits, and the goal arrives once
    the pose is back; a goal sent while no pose comes waits the same way."""
    start = SCENARIO.start_cell
    route = [start, WORLD.move_graph[start][0]]
    route.append(next(c for c in WORLD.move_graph[route[1]] if c != start))
    kobuki = replace(standin(start, checkpoint_file=str(tmp_path / "kobuki.json")), respawn=True)
    with launcher(ros_isolation, [kobuki, bridge(ros_isolation)], "gap") as run:
        p = BridgeProbe("probe_gap")
        try:
            p.spin_until(lambda: p.poses, START_TIMEOUT, "step-0 pose", [run])
            handle = p.send(1, route[2], [run])
            seen = len(p.commands)
            p.spin_until(lambda: any(c.linear.x or c.angular.z for c in p.commands[seen:]),
                         20.0, "the robot moving", [run])
            run.signal("kobuki", signal.SIGKILL)
            p.spin_until(lambda: p.status_with("waiting"), 10.0, "the WARN status", [run])
            status = p.status_with("waiting")
            assert status.level == b"\x01" and "no pose on '/odom' for " in status.message
            p.spin_until(lambda: p.commands[-1] == Twist(), 5.0, "the robot stopped", [run])
            result = goal_outcome(p, handle, 60.0, "the goal's result", [run])[1]
            assert result.success and result.cell == route[2], result.message
            run.signal("kobuki", signal.SIGKILL)
            p.spin_until(lambda: _age(p, p.odoms[-1]) > 1.5, 10.0, "odometry to stop", [run])
            result = p.goal(2, route[0], [run])
            assert result.success and result.cell == route[0], result.message
            # the cell pose is another topic than the goal's result: it may come just after it
            p.spin_until(lambda: len(p.poses) >= 3, 10.0, "the third cell pose", [run])
            assert [m.cell for m in p.poses] == [start, route[2], route[0]]
        finally:
            p.close()


def _age(p: BridgeProbe, odom) -> float:
    """Seconds since ``odom`` was stamped (both on the system clock)."""
    return (p.node.get_clock().now() - Time.from_msg(odom.header.stamp)).nanoseconds * 1e-9
