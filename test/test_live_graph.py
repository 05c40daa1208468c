"""What someone attaching to a running ``lightplace graph`` sees (issue 15, points 2 and 4).

The mission runs as the real command in a subprocess; this test is the independent subscriber
on the chosen domain: it must see every step report, a status on ``/diagnostics`` from every
node at least once a second, and only stamped headers.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from nav_msgs.msg import OccupancyGrid, Path  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from lightplace_msgs.msg import (BeliefState, CellPose, LightConfiguration,  # noqa: E402
                                 Measurement, Plan, StepReport)

from lightplace_ros.core.mission import MissionSettings, run_mission  # noqa: E402
from lightplace_ros.graph import SIM_GRAPH  # noqa: E402
from lightplace_ros.nodes.qos import BELIEF, DIAGNOSTICS, HISTORY, LATCHED  # noqa: E402
from lightplace_ros.ros_env import strip_wheels_bootstrap  # noqa: E402

from field_helpers import RosProbe  # noqa: E402

pytestmark = pytest.mark.timeout(300)

STEPS = 8
NODES = [name for name, _ in SIM_GRAPH] + ["mission_monitor"]
#: every stamped topic of the sim graph, with its type and the QoS its publisher offers
STAMPED = {"step_report": (StepReport, HISTORY), "robot_pose": (CellPose, HISTORY),
           "measurement": (Measurement, HISTORY), "light_configuration": (LightConfiguration, HISTORY),
           "belief": (BeliefState, BELIEF), "plan": (Plan, LATCHED),
           "planned_path": (Path, LATCHED), "path": (Path, LATCHED),
           "desired_map": (OccupancyGrid, LATCHED), "sim/true_map": (OccupancyGrid, LATCHED),
           "belief/mean_map": (OccupancyGrid, LATCHED), "belief/std_map": (OccupancyGrid, LATCHED),
           "lights": (MarkerArray, LATCHED), "/diagnostics": (DiagnosticArray, DIAGNOSTICS)}


def _headers(msg):
    """Every header in ``msg``: its own and those of the poses / markers it carries."""
    if isinstance(msg, MarkerArray):
        return [m.header for m in msg.markers]
    return [msg.header] + [p.header for p in getattr(msg, "poses", [])]


@pytest.mark.parametrize("how", ["--domain-id", "ROS_DOMAIN_ID"])
def test_attached_subscriber_sees_reports_diagnostics_and_stamps(ros_isolation, how):
    domain = ros_isolation.domain_id
    env = strip_wheels_bootstrap(dict(os.environ))
    command = [sys.executable, "-m", "lightplace_ros.cli", "graph", "--steps", str(STEPS),
               "--json", "--timeout", "240"]
    if how == "--domain-id":
        env.pop("ROS_DOMAIN_ID")
        command += ["--domain-id", str(domain)]
    else:
        env["ROS_DOMAIN_ID"] = str(domain)

    p = RosProbe("attached_probe")   # on the test's domain, before the graph starts
    reports: dict[int, StepReport] = {}
    diagnostics: dict[str, list[float]] = {name: [] for name in NODES}
    unstamped: list[str] = []
    last_report: list[float] = []

    def on_message(topic):
        def callback(msg):
            if any(h.stamp.sec == 0 and h.stamp.nanosec == 0 for h in _headers(msg)):
                unstamped.append(topic)
            if topic == "step_report":
                reports[msg.step] = msg
                last_report[:] = [time.monotonic()]
            if topic == "/diagnostics":
                for status in msg.status:
                    if status.name in diagnostics:
                        diagnostics[status.name].append(time.monotonic())
        return callback

    for topic, (msg_type, qos) in STAMPED.items():
        p.node.create_subscription(msg_type, topic, on_message(topic), qos)
    graph = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, cwd=ros_isolation.run_dir.parent)
    try:
        p.spin_until(lambda: graph.poll() is not None, 250.0, "the graph command to finish")
        out, err = graph.communicate()
    finally:
        if graph.poll() is None:
            graph.kill()
        p.close()
    assert graph.returncode == 0, err
    # what a pip install can run (it has no ros2 command), and the full ROS install's line
    assert f"to attach: ROS_DOMAIN_ID={domain} lightplace record -o live.mcap" in err
    assert f"ROS_DOMAIN_ID={domain} ros2 topic echo /step_report" in err
    result = json.loads(out)
    oracle = run_mission(MissionSettings(steps=STEPS)).to_json_dict(timings=False)
    assert result["path"] == oracle["path"]

    assert sorted(reports) == list(range(STEPS + 1)), "the attached subscriber missed reports"
    assert unstamped == [], f"messages with stamp 0 on {sorted(set(unstamped))}"
    # at least one status a second from every node, from its first status to the last report
    for name, times in diagnostics.items():
        assert times, f"no status from {name} on /diagnostics"
        during = [t for t in times if t <= last_report[0]]
        span = last_report[0] - times[0]
        gaps = [b - a for a, b in zip(during, during[1:])] or [0.0]
        assert len(during) >= int(span), (f"{name}: {len(during)} statuses in {span:.1f} s "
                                          f"(largest gap {max(gaps):.2f} s)")
