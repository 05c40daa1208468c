"""A plain ``colcon build`` (no ``--symlink-install``) of both packages, as docs/install-robot.md
tells a ROS 2 Jazzy machine to, runs a mission from ``install/`` alone that equals ``lightplace mission``
(issue 15, point 1).

The underlay is ``/opt/ros/jazzy`` where it exists; elsewhere this venv stands in for it
(``scripts/ros_underlay.bash``: rclpy, the message packages, ament and rosidl from the ros-jazzy
wheels, colcon from PyPI). The workspace is a temporary directory whose ``src/`` links to this
repository, as in docs/install-robot.md.
"""
from __future__ import annotations

import json
import os
import shlex
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from lightplace_ros.core.mission import MissionSettings
from lightplace_ros.ros_env import strip_wheels_bootstrap

from oracle import assert_equals_mission

pytestmark = [pytest.mark.timeout(600),
              pytest.mark.slow(reason="every test needs the module's plain colcon build of both "
                                      "packages (rosidl's C++: about a minute) first")]

REPO = Path(__file__).resolve().parents[1]
ROS_UNDERLAY = Path("/opt/ros/jazzy/setup.bash")
#: elsewhere the venv running this test stands in for it
VENV_UNDERLAY = f"{shlex.quote(str(REPO / 'scripts' / 'ros_underlay.bash'))} {shlex.quote(sys.prefix)}"
UNDERLAY = shlex.quote(str(ROS_UNDERLAY)) if ROS_UNDERLAY.exists() else VENV_UNDERLAY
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
    script = f"source {UNDERLAY}"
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
    assert_equals_mission(graph, settings)


# --- the launch files under the real ROS 2 launch ------------------------------------------------
#: what ``ros2 launch FILE name:=value ...`` does (ros2launch's launch_a_launch_file), without
#: needing ros2cli
ROS2_LAUNCH = """
import sys
import launch
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import AnyLaunchDescriptionSource
service = launch.LaunchService(argv=sys.argv[2:])
service.include_launch_description(launch.LaunchDescription([IncludeLaunchDescription(
    AnyLaunchDescriptionSource(sys.argv[1]),
    launch_arguments=[tuple(a.split(":=", 1)) for a in sys.argv[2:]])]))
sys.exit(service.run())
"""


@pytest.fixture
def ros2_launch(workspace, ros_isolation, tmp_path):
    """``run(launch_file, *arguments)``: a Popen of it in the workspace; skipped without the
    jazzy launch packages (they are not on PyPI; a full ROS install has them)."""
    env = strip_wheels_bootstrap(dict(os.environ))
    probe = _in_workspace(workspace, "python -c 'import launch_ros'", tmp_path, env)
    if probe.returncode != 0:
        pytest.skip("the ROS 2 Jazzy launch / launch_ros packages are not installed "
                    "(PyPI has no wheels of them; a full ROS install has)")
    share = workspace / "install" / "lightplace_ros" / "share" / "lightplace_ros" / "launch"
    script = tmp_path / "ros2_launch.py"
    script.write_text(ROS2_LAUNCH)

    def run(launch_file: str, *arguments: str) -> subprocess.Popen:
        command = " ".join(shlex.quote(a) for a in ["exec", "python", str(script),
                                                     str(share / launch_file), *arguments])
        return subprocess.Popen(
            ["bash", "-c", f"source {UNDERLAY} && source "
                           f"{shlex.quote(str(workspace / 'install' / 'setup.bash'))} && {command}"],
            cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            start_new_session=True)
    return run


def _params_file(path: Path, steps: int, sim_overrides: dict | None = None) -> Path:
    """params/sim.yaml with ``steps`` (and parameters of the sim node alone)."""
    import yaml
    params = yaml.safe_load((REPO / "params" / "sim.yaml").read_text())
    params["/**"]["ros__parameters"]["steps"] = steps
    if sim_overrides:
        params["/sim"] = {"ros__parameters": sim_overrides}
    path.write_text(yaml.safe_dump(params))
    return path


def test_sim_launch_exit_status_is_the_mission_outcome(ros2_launch, tmp_path):
    result_file = tmp_path / "result.json"
    done = ros2_launch("sim.launch.py", f"params_file:={_params_file(tmp_path / 'p.yaml', 5)}",
                       f"result_file:={result_file}")
    out, _ = done.communicate(timeout=240)
    assert done.returncode == 0, out
    assert_equals_mission(json.loads(result_file.read_text()), MissionSettings(steps=5))

    # the sim refuses its parameters and exits 2 at start: the launch fails, naming it
    bad = _params_file(tmp_path / "bad.yaml", 5, {"sensor_noise_std": -1.0})
    failed = ros2_launch("sim.launch.py", f"params_file:={bad}", f"result_file:={result_file}.2")
    out, _ = failed.communicate(timeout=240)
    assert failed.returncode == 1, out
    assert "exited with code 2 while the graph was running" in out and "lightplace_sim" in out
    # the others stop cleanly; the monitor, stopped before it had a result, says so (exit 1)
    after = out.split("while the graph was running")[1]
    assert [line for line in after.splitlines() if "process has died" in line] == [
        line for line in after.splitlines() if "process has died" in line
        and "lightplace_mission_monitor" in line and "exit code 1" in line]


def test_sigint_to_launch_alone_stops_every_node_cleanly(ros2_launch, tmp_path):
    """A SIGINT to the launch process only (kill -INT, a supervisor) during the mission: every
    node gets it at once and ends; plain launch would wait 5 s and then log SIGTERM
    escalations."""
    pytest.importorskip("rclpy")
    from lightplace_msgs.msg import StepReport
    from lightplace_ros.nodes.qos import HISTORY
    from field_helpers import RosProbe

    run = ros2_launch("sim.launch.py", f"params_file:={_params_file(tmp_path / 'p.yaml', 100)}",
                      f"result_file:={tmp_path / 'result.json'}")
    probe = RosProbe("launch_probe")     # on the test's domain, like the launched nodes
    reports = []
    try:
        probe.node.create_subscription(StepReport, "step_report", reports.append, HISTORY)
        probe.spin_until(lambda: len(reports) >= 3 or run.poll() is not None, 240.0,
                         "the mission under way")
    finally:
        probe.close()
    assert run.poll() is None, run.communicate()[0]
    run.send_signal(signal.SIGINT)
    out, _ = run.communicate(timeout=60)
    assert run.returncode == 0, out
    assert "escalating to 'SIGTERM'" not in out, out
    # every node ends at once; the monitor, stopped before the mission's end, exits 1 with
    # "no result written": no false success (issue 29)
    assert out.count("process has finished cleanly") == 5, out
    died = [line for line in out.splitlines() if "process has died" in line]
    assert len(died) == 1 and "lightplace_mission_monitor" in died[0] and "exit code 1" in died[0]
    assert "stopped before the mission ended: no result written" in out


def _short_field_params(path: Path) -> Path:
    """params/field.yaml with a 3-step mission (the launch tests need an end, not a field day)."""
    import yaml
    params = yaml.safe_load((REPO / "params" / "field.yaml").read_text())
    params["/**"]["ros__parameters"]["steps"] = 3
    path.write_text(yaml.safe_dump(params))
    return path


def test_calibration_reaches_a_field_run_from_a_plain_install(workspace, ros_isolation, tmp_path):
    """``lightplace calibrate`` from install/ writes the config folder, and a field start from
    install/ (a rehearsal: the same graph) runs on the calibrated constants."""
    import yaml
    env = strip_wheels_bootstrap(dict(os.environ))
    config, runs = tmp_path / "config", tmp_path / "runs"
    readings = tmp_path / "readings.csv"
    readings.write_text("distance_m,reading\n" + "".join(
        f"{d},{2500.0 / d**2}\n" for d in (0.5, 1.0, 1.5, 2.0, 3.0) for _ in range(2)))
    calibrate = _in_workspace(workspace, f"{workspace / COMMAND} calibrate {readings} "
                                         f"--config-dir {config} --no-background", tmp_path, env)
    assert calibrate.returncode == 0, calibrate.stderr
    rehearse = _in_workspace(workspace, f"{workspace / COMMAND} rehearse --config-dir {config} "
                                        f"--steps 3 --no-survey --time-scale 5 --runs-dir {runs} "
                                        f"--domain-id {ros_isolation.domain_id} -q", tmp_path, env)
    assert rehearse.returncode == 0, rehearse.stderr[-3000:]
    (folder,) = runs.iterdir()
    used = yaml.safe_load((folder / "params.yaml").read_text())
    assert used["light_sensor"]["ros__parameters"]["sensor_intensity_constant"] == \
        pytest.approx(2500.0, rel=1e-4)
    level = Path(used["/**"]["ros__parameters"]["level"])     # the run folder's own copy
    assert level.parent == folder
    assert level.read_text() == (config / "levels" / "field.yaml").read_text()
    assert json.loads((folder / "field_result.json").read_text())["survey"] is False


def test_field_launch_rehearsal_ends_by_itself_with_exit_0(ros2_launch, tmp_path):
    """``ros2 launch lightplace_ros field.launch.py rehearsal:=true``: the field graph against
    the stand-ins, mission and survey, ends with 0 once the result is written."""
    params = _short_field_params(tmp_path / "field.yaml")
    runs = tmp_path / "runs"
    arguments = (f"params_file:={params}", "rehearsal:=true", "time_scale:=5",
                 f"runs_dir:={runs}")
    done = ros2_launch("field.launch.py", *arguments)
    out, _ = done.communicate(timeout=500)
    assert done.returncode == 0, out[-5000:]
    (folder,) = runs.iterdir()
    assert f"field run folder (new): {folder}" in out
    result = json.loads((folder / "field_result.json").read_text())
    assert result["summary"]["n_cells"] >= 150


def _descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (from /proc's children lists)."""
    try:
        children = [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []
    return [d for c in children for d in (c, *_descendants(c))]


def test_field_launch_restarts_a_killed_node_alone_and_ends_with_exit_0(ros2_launch, tmp_path):
    """Under ``ros2 launch`` a field node killed mid-mission (here the light sensor, SIGKILL
    after its first measurement) is started again by launch's respawn, the run rules log it
    instead of ending the launch, and the run ends by itself with exit 0."""
    import re
    params = _short_field_params(tmp_path / "field.yaml")
    runs = tmp_path / "runs"
    done = ros2_launch("field.launch.py", f"params_file:={params}", "rehearsal:=true",
                       "time_scale:=5", "survey:=false", f"runs_dir:={runs}")
    lines = []
    for line in done.stdout:
        lines.append(line)
        if re.search(r"measured step 1\b", line):
            (victim,) = [p for p in _descendants(done.pid)
                         if b"lightplace_light_sensor" in Path(f"/proc/{p}/cmdline").read_bytes()]
            os.kill(victim, signal.SIGKILL)
            break
    out = "".join(lines) + done.communicate(timeout=300)[0]
    assert done.returncode == 0, out[-5000:]
    assert re.search(r"\[launcher\] 'lightplace_light_sensor-\d+' exited with -9 \(SIGKILL\); "
                     r"restarted \(1 of 3\)", out), out[-5000:]
    (folder,) = runs.iterdir()
    assert json.loads((folder / "field_result.json").read_text())["survey"] is False
