"""A plain ``colcon build`` (no ``--symlink-install``) of both packages, as the README tells a
ROS 2 Jazzy machine to, runs a mission from ``install/`` alone that equals ``lightplace mission``
(issue 15, point 1).

The underlay is ``/opt/ros/jazzy`` where it exists; elsewhere this venv stands in for it (rclpy,
the message packages, ament and rosidl from the ros-jazzy wheels, colcon from PyPI). The
workspace is a temporary directory whose ``src/`` links to this repository, as in the README.
"""
from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from lightplace_ros.core.mission import MissionSettings, run_mission
from lightplace_ros.ros_env import strip_wheels_bootstrap

pytestmark = pytest.mark.timeout(600)

REPO = Path(__file__).resolve().parents[1]
ROS_UNDERLAY = Path("/opt/ros/jazzy/setup.bash")
UNDERLAY = ROS_UNDERLAY if ROS_UNDERLAY.exists() else Path(sys.prefix) / "bin" / "activate"
#: where ``ros2 run lightplace_ros lightplace`` finds the command in a colcon install
COMMAND = Path("install", "lightplace_ros", "lib", "lightplace_ros", "lightplace")

#: run from install/ only: which copies of the packages, params and libraries are in use
WHERE = """
import json
import lightplace_ros, lightplace_msgs
from rclpy.serialization import serialize_message
from lightplace_msgs.msg import StepReport
from lightplace_ros.core.params import params_file
serialize_message(StepReport())   # loads the message package's typesupport libraries
libraries = sorted({line.split()[-1] for line in open("/proc/self/maps") if "lightplace_msgs" in line})
print(json.dumps([lightplace_ros.__file__, lightplace_msgs.__file__, str(params_file("levels")),
                  *libraries]))
"""


def _in_workspace(workspace: Path, command: str, cwd: Path, env: dict[str, str],
                  overlay: bool = True) -> subprocess.CompletedProcess:
    """``command`` in bash after sourcing the underlay (and the workspace's install/)."""
    script = f"source {shlex.quote(str(UNDERLAY))}"
    if overlay:
        script += f" && source {shlex.quote(str(workspace / 'install' / 'setup.bash'))}"
    return subprocess.run(["bash", "-c", f"{script} && {command}"], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=540)


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> Path:
    """Both packages built with a plain colcon install (about a minute, mostly rosidl)."""
    ws = tmp_path_factory.mktemp("colcon_ws")
    (ws / "src").mkdir()
    (ws / "src" / "lightplace_ros").symlink_to(REPO)
    (ws / "src" / "lightplace_msgs").symlink_to(REPO / "msg_defs")
    env = strip_wheels_bootstrap(dict(os.environ))
    env["COLCON_HOME"] = str(ws / "colcon_home")    # no user defaults.yaml
    build = _in_workspace(ws, "colcon build --packages-select lightplace_msgs lightplace_ros "
                              "--event-handlers console_direct-", ws, env, overlay=False)
    assert build.returncode == 0, f"colcon build failed:\n{build.stdout[-3000:]}\n{build.stderr[-3000:]}"
    installed = next((ws / "install" / "lightplace_ros").glob("lib/python3*/site-packages/lightplace_ros"))
    assert not (installed / "core" / "params.py").is_symlink(), "a plain install copies the code"
    return ws


def test_plain_colcon_install_runs_the_mission_from_install(workspace, ros_isolation):
    env = strip_wheels_bootstrap(dict(os.environ))
    cwd = ros_isolation.run_dir.parent       # not the repository: nothing imported from there
    where = _in_workspace(workspace, f"python -c {shlex.quote(WHERE)}", cwd, env)
    assert where.returncode == 0, where.stderr
    install = str(workspace / "install") + os.sep
    outside = [path for path in json.loads(where.stdout) if not path.startswith(install)]
    assert outside == [], f"used from outside install/: {outside}"

    settings = MissionSettings(steps=5)
    mission = _in_workspace(workspace, f"{workspace / COMMAND} graph --steps 5 --json "
                                       f"--domain-id {ros_isolation.domain_id}", cwd, env)
    assert mission.returncode == 0, mission.stderr[-3000:]
    graph = json.loads(mission.stdout)
    oracle = run_mission(settings).to_json_dict(timings=False)
    assert graph["settings"] == oracle["settings"]
    assert graph["path"] == oracle["path"]
    assert graph["placement_steps"] == oracle["placement_steps"]
    assert graph["rmse_per_step"] == pytest.approx(oracle["rmse_per_step"], abs=1e-9)
    assert graph["log_likelihood_per_step"] == pytest.approx(oracle["log_likelihood_per_step"],
                                                             abs=1e-9)
    assert graph["final_configuration"] == oracle["final_configuration"]
