"""Shared by the Turtlebot bridge tests (test_bridge_*.py): the stand-in and bridge specs on
the field world (grid corner at ORIGIN in the odom frame), a goal round trip, and a probe
that records the bridge's topics."""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from lightplace_msgs.action import GoToCell
from lightplace_msgs.msg import CellPose
from nav_msgs.msg import Odometry
from rclpy.action import ActionClient
from std_msgs.msg import String

from lightplace_ros.core.light.scenario import make_scenario
from lightplace_ros.launcher import NodeSpec
from lightplace_ros.nodes.qos import DIAGNOSTICS, HISTORY

from field_helpers import RosProbe, field_params, goal_outcome, send_goal

SCENARIO = make_scenario("field", 1, 0)
WORLD = SCENARIO.world
MISSION = {"level": "field", "env_seed": 1, "seed": 0, "steps": 4}
ORIGIN = (1.0, -0.5)      # the grid's corner in the odom frame
TIME_SCALE = 4.0


def standin(cell: int, **params) -> NodeSpec:
    x, y = WORLD.cell_centres[cell]
    return NodeSpec(name="kobuki", module="lightplace_ros.nodes.kobuki_standin_node",
                    parameters={"x": float(x) + ORIGIN[0], "y": float(y) + ORIGIN[1],
                                "time_scale": TIME_SCALE, **params})


def bridge(iso, **params) -> NodeSpec:
    return NodeSpec(name="turtlebot_bridge", module="lightplace_ros.nodes.turtlebot_bridge_node",
                    params_file=field_params(iso.run_dir.parent, **{
                        "/**": MISSION, "turtlebot_bridge": {
                            "grid_origin_x": ORIGIN[0], "grid_origin_y": ORIGIN[1],
                            "control_rate_hz": 50.0, "pose_jump_speed": 0.7 * TIME_SCALE,
                            **params}}))


def grid_xy(odom: Odometry) -> tuple[float, float]:
    return odom.pose.pose.position.x - ORIGIN[0], odom.pose.pose.position.y - ORIGIN[1]


class BridgeProbe(RosProbe):
    """A probe recording poses, odometry, commands (with the count of events seen before
    each), the bridge's /diagnostics statuses; ``trigger`` drives the stand-in."""

    def __init__(self, name: str):
        super().__init__(name)
        self.poses, self.odoms, self.commands, self.statuses = [], [], [], []
        node = self.node
        node.create_subscription(CellPose, "robot_pose", self.poses.append, HISTORY)
        node.create_subscription(Odometry, "odom", self.odoms.append, 100)
        node.create_subscription(Twist, "commands/velocity", self.commands.append, 100)
        node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: self.statuses.extend(
            s for s in m.status if s.name == "turtlebot_bridge"), DIAGNOSTICS)
        self.client = ActionClient(node, GoToCell, "go_to_cell")
        self.trigger_pub = node.create_publisher(String, "standin/trigger", 10)

    def goal(self, step: int, cell: int, watch, feedback=None, timeout: float = 60.0):
        return goal_outcome(self, self.send(step, cell, watch, feedback), timeout,
                            f"result of step {step}", watch)[1]

    def send(self, step: int, cell: int, watch, feedback=None):
        return send_goal(self, self.client, GoToCell.Goal(step=step, cell=int(cell)), watch,
                         feedback)

    def trigger(self, text: str, watch) -> None:
        self.spin_until(lambda: self.trigger_pub.get_subscription_count() >= 1, 30.0,
                        "the stand-in's trigger topic", watch)
        self.trigger_pub.publish(String(data=text))

    def status_with(self, text: str):
        return next((s for s in reversed(self.statuses) if text in s.message), None)
