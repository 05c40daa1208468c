"""The maps mean something (issue 28, "Done means" 5): obstacle cells are distinguishable from
light, every map has a fixed colour scale (the std map's does not follow its own maximum), and
the graph publishes the obstacles, the measured cells and the live robot pose."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import OccupancyGrid  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from lightplace_msgs.msg import BeliefState, Measurement  # noqa: E402

from lightplace_ros import conversions  # noqa: E402
from lightplace_ros.core.light.scenario import make_scenario  # noqa: E402
from lightplace_ros.nodes.qos import BELIEF, HISTORY, LATCHED  # noqa: E402
from lightplace_ros.ros_env import strip_wheels_bootstrap  # noqa: E402

from field_helpers import RosProbe  # noqa: E402

pytestmark = pytest.mark.timeout(200)
SCENARIO = make_scenario("A", 1, 0)
STEPS = 5
#: every message, not only the latest (the maps are latched, depth 1)
EVERY = QoSProfile(depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def encoded(values, scale):
    """The codes expected in a free cell, computed here (0..98 linear, saturating)."""
    return np.where(np.isfinite(values),
                    np.round(np.clip(np.nan_to_num(values) / scale * 98.0, 0, 98)), -1)


def test_obstacles_never_share_a_code_with_light():
    world = SCENARIO.world
    assert not world.free_mask.all(), "the level needs an obstacle for this test"
    values = np.linspace(0.0, 5.0, world.free_cells.size)    # far above the scale too
    values[3] = np.nan
    data = np.array(conversions.grid_to_msg(world, values, 1.0, None).data)
    assert (data[~world.free_mask] == conversions.OBSTACLE).all()
    free = data[world.free_cells]
    assert free.max() == conversions.LIGHT_MAX < conversions.OBSTACLE and free[3] == -1
    np.testing.assert_array_equal(free, encoded(values, 1.0))
    layer = np.array(conversions.obstacles_to_msg(world, None).data)
    np.testing.assert_array_equal(layer, np.where(world.free_mask, 0, 100))


def test_the_graph_publishes_fixed_scale_maps_obstacles_measured_cells_and_pose(ros_isolation):
    env = strip_wheels_bootstrap(dict(os.environ))
    env["ROS_DOMAIN_ID"] = str(ros_isolation.domain_id)
    p = RosProbe("map_semantics_probe")
    got: dict[str, list] = {k: [] for k in ("belief", "std", "mean", "error", "obstacles",
                                            "measured", "pose", "measurement")}
    for key, topic, cls, qos in (
            ("belief", "belief", BeliefState, BELIEF), ("std", "belief/std_map", OccupancyGrid, EVERY),
            ("mean", "belief/mean_map", OccupancyGrid, EVERY),
            ("error", "belief/error_map", OccupancyGrid, EVERY),
            ("obstacles", "obstacles", OccupancyGrid, LATCHED),
            ("measured", "measured_cells", MarkerArray, EVERY),
            ("pose", "robot/pose", PoseStamped, EVERY),
            ("measurement", "measurement", Measurement, HISTORY)):
        p.node.create_subscription(cls, topic, got[key].append, qos)
    graph = subprocess.Popen([sys.executable, "-m", "lightplace_ros.cli", "graph", "--steps", str(STEPS), "--timeout", "150"], env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             cwd=ros_isolation.run_dir.parent)
    try:
        p.spin_until(lambda: graph.poll() is not None and len(got["std"]) == len(got["belief"])
                     and len(got["measured"]) >= STEPS, 180.0, "the graph and its maps")
        err = graph.communicate()[1]
    finally:
        if graph.poll() is None:
            graph.kill()
        p.close()
    assert graph.returncode == 0, err
    world, scale = SCENARIO.world, 1.5 * SCENARIO.desired.max()
    beliefs = {(b.header.stamp.sec, b.header.stamp.nanosec): b for b in got["belief"]}
    assert len(got["std"]) == len(beliefs) >= STEPS
    for key, maps in (("std", got["std"]), ("mean", got["mean"]), ("error", got["error"])):
        for grid in maps:
            belief = beliefs[(grid.header.stamp.sec, grid.header.stamp.nanosec)]
            mean, std = np.array(belief.mean), np.array(belief.std)
            values, fixed = {"std": (std, 0.5 * scale), "mean": (mean, scale),
                             "error": (abs(mean - SCENARIO.desired), scale)}[key]
            data = np.array(grid.data)
            np.testing.assert_array_equal(data[world.free_cells], encoded(values, fixed))
            assert (data[~world.free_mask] == 100).all()
    # the std map's colours follow the std, not its own maximum: its peak code changes
    assert len({int(np.array(g.data)[world.free_cells].max()) for g in got["std"]}) > 1
    np.testing.assert_array_equal(np.array(got["obstacles"][-1].data),
                                  np.where(world.free_mask, 0, 100))
    cells = [m.cell for m in got["measurement"]]
    points = got["measured"][-1].markers[0].points
    np.testing.assert_array_equal([(q.x, q.y) for q in points],
                                  world.cell_centres[sorted(set(cells))])
    last = got["pose"][-1]
    assert last.header.frame_id == "grid"
    np.testing.assert_array_equal((last.pose.position.x, last.pose.position.y),
                                  world.cell_centres[cells[-1]])
