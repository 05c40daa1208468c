"""A paused mission continues on the nodes' ``~/resume`` services through ``lightplace resume``
(issue 26), and ends exactly as an uninterrupted one.

The planner's goals and the placer's requests go through relays in the probe (test/goal_relay):
configuration 0 is refused once (the placer pauses), the goal of step 2 fails once (the planner
pauses), the goal of step 3 is held while ``lightplace resume`` finds nothing paused.
"""
from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace

import pytest

rclpy = pytest.importorskip("rclpy")

from std_msgs.msg import String  # noqa: E402

from lightplace_msgs.action import ApplyConfiguration, GoToCell  # noqa: E402
from lightplace_msgs.msg import CellPose  # noqa: E402

from field_helpers import RosProbe, launcher  # noqa: E402
from goal_relay import GoalRelay, moved  # noqa: E402
from lightplace_ros import ros_env  # noqa: E402
from lightplace_ros.core.mission import MissionSettings, run_mission  # noqa: E402
from lightplace_ros.graph import sim_graph_specs  # noqa: E402
from lightplace_ros.nodes.qos import HISTORY, LATCHED  # noqa: E402

pytestmark = pytest.mark.timeout(300)
START_TIMEOUT = 90.0


def lightplace_resume(p: RosProbe, iso, watch, timeout: float) -> subprocess.CompletedProcess:
    """``lightplace resume`` in the test's domain, the probe spinning (its relays serve)."""
    proc = subprocess.Popen([sys.executable, "-m", "lightplace_ros.cli", "resume", "--domain-id",
                             str(iso.domain_id), "--timeout", str(timeout)],
                            env=ros_env.same_interpreter_env(iso.env), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    p.spin_until(lambda: proc.poll() is not None, timeout + 60.0, "lightplace resume", watch)
    out, err = proc.communicate()
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def once(condition, result):
    """A relay's ``fail``: ``result`` for the first goal meeting ``condition``, then None."""
    failed = []

    def fail(goal):
        if condition(goal) and not failed:
            failed.append(goal)
            return result()
        return None
    return fail


def test_paused_planner_and_placer_resume_on_the_service_and_the_mission_is_unchanged(
        ros_isolation):
    settings = MissionSettings(level="A", env_seed=1, seed=0, steps=5)
    oracle = run_mission(settings).to_json_dict(timings=False)
    result_file = ros_isolation.run_dir / "result.json"
    remaps = {"planner": moved("go_to_cell"), "placer": moved("apply_configuration")}
    specs = [replace(s, remaps={**s.remaps, **remaps.get(s.name, {})})
             for s in sim_graph_specs(settings, result_file)]
    p = RosProbe("probe_resume")
    poses: list[CellPose] = []
    paused: dict[str, str] = {}
    try:
        p.node.create_subscription(CellPose, "robot_pose", poses.append, HISTORY)
        for name in ("planner", "placer"):
            p.node.create_subscription(String, f"/{name}/paused",
                                       lambda m, n=name: paused.__setitem__(n, m.data), LATCHED)
        lights = GoalRelay(p.node, ApplyConfiguration, "apply_configuration", fail=once(
            lambda g: g.configuration.config_id == 0,
            lambda: ApplyConfiguration.Result(accepted=False, message="aborted by the test")))
        moves = GoalRelay(p.node, GoToCell, "go_to_cell", fail=once(
            lambda g: g.step == 2,
            lambda: GoToCell.Result(success=False, cell=poses[-1].cell, message="blocked: test")),
            hold=lambda g: g.step == 3)
        with launcher(ros_isolation, specs, "graph") as graph:
            p.spin_until(lambda: paused.get("placer") and "planner" in paused, START_TIMEOUT,
                         "the placer paused", [graph])
            assert paused["placer"] == ("configuration not applied, mission paused: "
                                        "aborted by the test")
            assert paused["planner"] == ""
            done = lightplace_resume(p, ros_isolation, [graph], 20.0)
            assert done.returncode == 0, done.stderr
            assert sorted(done.stdout.splitlines()) == [
                "placer: resumed: asked for configuration 0 (step 0)", "planner: not paused"]
            p.spin_until(lambda: paused.get("planner"), 60.0, "the planner paused", [graph])
            assert paused["placer"] == ""
            assert paused["planner"] == "goal of step 2 failed: blocked: test; mission paused"
            cell = moves.received[-1].cell
            done = lightplace_resume(p, ros_isolation, [graph], 20.0)
            assert done.returncode == 0, done.stderr
            assert f"planner: resumed: sent the goal of step 2 (cell {cell})" in done.stdout
            p.spin_until(lambda: moves.held, 60.0, "the goal of step 3", [graph])
            assert paused == {"planner": "", "placer": ""}
            done = lightplace_resume(p, ros_isolation, [graph], 20.0)   # nothing paused
            assert done.returncode == 1
            assert sorted(done.stdout.splitlines()) == ["placer: not paused", "planner: not paused"]
            assert done.stderr.strip() == "lightplace resume: no node was paused"
            moves.release.set_result(True)
            p.spin_until(lambda: graph.poll() is not None, 120.0, "the mission to end")
            assert graph.result.ok, graph.result.message + "\n" + graph.result.stderr_tail
        for node in ("planner", "placer"):
            assert "Traceback" not in graph.stderr(node)
        assert "(call /planner/resume to resume)" in graph.stderr("planner")
        done = lightplace_resume(p, ros_isolation, [], 2.0)   # the graph is gone
        assert done.returncode == 1
        assert done.stdout == ""
        assert done.stderr.strip() == (f"lightplace resume: no resume service found in "
                                       f"ROS_DOMAIN_ID {ros_isolation.domain_id} within 2 s")
    finally:
        p.close()
    # the same goal and the same request again: the mission is the uninterrupted one
    assert [(g.step, g.cell) for g in moves.received].count((2, cell)) == 2
    assert [g.configuration.config_id for g in lights.received][:2] == [0, 0]
    result = json.loads(result_file.read_text(encoding="utf-8"))
    assert result["path"] == oracle["path"]
    assert result["placement_steps"] == oracle["placement_steps"]
    assert result["rmse_per_step"] == pytest.approx(oracle["rmse_per_step"], abs=1e-9)
