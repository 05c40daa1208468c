"""The field run end to end, as a person rehearses it the day before (issue 26): ``lightplace
rehearse`` starts the field graph against the stand-ins, the mission ends, the survey measures
every free cell, the run folder holds the bag, checkpoints, settings and result, and a run
killed with SIGKILL anywhere resumes to the same result as an uninterrupted one."""
from __future__ import annotations

import copy
import json
import math
import re
from pathlib import Path

import pytest
import yaml

pytest.importorskip("rclpy")

from field_helpers import FIELD_PARAMS, field_params  # noqa: E402
from rehearsal_helpers import (bag_messages, kill_all, kill_leftovers,  # noqa: E402
                               kill_node, start_rehearsal, wait_for_log)

pytestmark = pytest.mark.timeout(1500)

#: the stand-ins' speed-up: a 70-step mission plus a 158-cell survey in a few minutes
TIME_SCALE = "10"
#: the simulated lux sensor's noise (model units) and the light sensor's readings per stop
NOISE_STD = 1.0
FIELD = yaml.safe_load(FIELD_PARAMS.read_text())
BUFFER = FIELD["light_sensor"]["ros__parameters"]["buffer_size"]
#: a stop's error is the median of BUFFER noise draws; its std is about 1.2533 sigma / sqrt(N)
MEDIAN_STD = 1.2533 * NOISE_STD / math.sqrt(BUFFER)


@pytest.fixture(autouse=True)
def _no_rehearsal_left_running():
    yield
    kill_leftovers()


def _result(run) -> dict:
    return json.loads((run.folder / "field_result.json").read_text())


@pytest.mark.slow(reason="the one full rehearsal: a 70-step mission and the field level's "
                         "158-stop survey at time scale 10 (about 3.5 min)")
def test_seventy_step_rehearsal_and_survey_end_by_themselves_and_judge_the_light(ros_isolation,
                                                                                  tmp_path):
    everyone = FIELD["/**"]["ros__parameters"]
    most, apart = everyone["max_reconfigurations"], everyone["min_steps_between_reconfigurations"]
    run = start_rehearsal(ros_isolation, tmp_path / "runs", "--params-file", str(FIELD_PARAMS),
                          "--time-scale", TIME_SCALE,
                          "--sensor-noise", str(NOISE_STD), "--json")
    assert run.wait(1300) == 0, run.stderr()[-4000:]
    printed = json.loads(run.stdout())
    folder = run.folder
    result = _result(run)
    assert printed == result
    # the run folder holds everything the day leaves
    for name in ("params.yaml", "run.yaml", "bag_1.mcap", "field_result.json", "field_result.png"):
        assert (folder / name).is_file(), name
    for node in ("turtlebot_bridge", "light_sensor", "planner", "placer", "field_survey", "kobuki"):
        assert list((folder / "checkpoints").glob(f"{node}.json.*")), node
    # the settings used are the params file's, its level pointing at the room copied in
    used = yaml.safe_load((folder / "params.yaml").read_text())
    assert Path(used["/**"]["ros__parameters"].pop("level")) == folder / "level.yaml"
    expected = copy.deepcopy(FIELD)
    level = expected["/**"]["ros__parameters"].pop("level")
    assert used == expected
    assert (folder / "level.yaml").read_text() == \
        (FIELD_PARAMS.parent / "levels" / f"{level}.yaml").read_text()
    # every free cell the robot can reach was surveyed once, from the final configuration
    summary = result["summary"]
    cells = result["cells"]
    assert len({c["cell"] for c in cells}) == len(cells) == summary["n_cells"]
    assert summary["n_cells"] + len(result["unreached"]) == result["route"]["stops"]
    assert summary["n_cells"] >= 150
    # the survey measures what is there: each cell's error against the simulated truth is the
    # median of one stop's sensor noise, and the RMSE is within the noise band of the true one
    for c in cells:
        assert abs(c["measured"] - c["true"]) <= 5 * MEDIAN_STD, c
    assert abs(summary["rmse"] - summary["simulated_true_rmse"]) <= 3 * MEDIAN_STD
    assert summary["predicted_rmse"] > 0
    # the bag rebuilds the final belief, and the run kept the re-placement budget
    from lightplace_ros.bag.rebuild import rebuild
    rebuilt = rebuild(folder / "bag_1.mcap")
    assert rebuilt["final_step"] == 70 and rebuilt["compared"] > 70
    assert rebuilt["max_mean_diff"] <= 1e-9 and rebuilt["max_std_diff"] <= 1e-9
    recorded = bag_messages(folder, "/step_report", "/measurement", "/odom",
                            "/commands/velocity", "/light_sensor/raw", "/diagnostics")
    assert all(recorded[topic] for topic in recorded), {t: len(m) for t, m in recorded.items()}
    reports = {r.step: r for r in recorded["/step_report"]}
    assert sorted(reports) == list(range(71))
    placed = sorted(s for s, r in reports.items() if r.reconfigured)
    assert placed[0] == 0 and 1 < len(placed) <= most + 1
    assert all(b - a >= apart for a, b in zip(placed, placed[1:]))
    assert [reports[s].reconfigurations_left for s in placed] == [most - n for n in
                                                                   range(len(placed))]
    assert result["config_id"] == reports[70].config_id
    steps = [m.step for m in recorded["/measurement"]]
    assert steps == sorted(set(steps)) and steps[:70] == list(range(1, 71))


# --- resume after SIGKILL -------------------------------------------------------------------
#: a short mission that re-places the lights twice, so a prompt can be killed mid-mission; the
#: bridge's wall-clock stall and goal timeouts (5 s, 30 s: a real robot's) made long enough that
#: a machine loaded by other work does not pause the mission (nothing here is blocked)
SHORT = {"/**": {"steps": 12, "max_reconfigurations": 2, "min_steps_between_reconfigurations": 4},
         "operator": {"delay": 10.0},
         "turtlebot_bridge": {"stall_timeout": 60.0, "goal_timeout": 300.0}}
#: the runs below survey 50 of the 158 cells (spread over the room: --survey-budget), still past
#: the last kill point ("survey: 40 of"): the whole survey is most of a short run's time, and
#: the one full rehearsal above has it
BUDGET = ("--survey-budget", "50")


def _outcome(run) -> dict:
    """What must not differ between an uninterrupted and a resumed run (a message a restarted
    node published again, the same, counts once)."""
    recorded = bag_messages(run.folder, "/measurement", "/light_configuration")
    result = _result(run)
    once = lambda messages: list(dict.fromkeys(messages))   # noqa: E731
    return {
        "measurements": once((m.step, m.config_id, m.cell, m.value, m.variance)
                             for m in recorded["/measurement"]),
        "configurations": once((c.config_id, c.step, tuple((p.x, p.y) for p in c.positions),
                                tuple(c.brightness)) for c in recorded["/light_configuration"]),
        "survey": [(c["cell"], c["measured"], c["measured_std"], c["belief_mean"], c["belief_std"])
                   for c in result["cells"]],
        "summary": {k: v for k, v in result["summary"].items()},
        "route": result["route"]["cells"],
    }


@pytest.fixture(scope="module")
def short_params(tmp_path_factory):
    return field_params(tmp_path_factory.mktemp("params"), **SHORT)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory, short_params):
    from lightplace_ros import ros_env
    from conftest import RosTestEnv
    base = tmp_path_factory.mktemp("uninterrupted")
    domain = ros_env.pick_domain_id()
    iso = RosTestEnv(domain, base / "ros", ros_env.isolated_env(base / "ros", domain))
    run = start_rehearsal(iso, base / "runs", "--params-file", short_params, "--time-scale",
                          TIME_SCALE, *BUDGET, "-q")
    assert run.wait(900) == 0, run.stderr()[-4000:]
    return _outcome(run)


#: where the whole rehearsal is killed, in the order the moments come: (node whose log names
#: the moment, the line); each start but the first is the resume of the one killed before it
KILL_POINTS = {
    "mid-mission": ("light_sensor", r"measured step 6\b"),
    "operator prompt": ("operator", r"request .*configuration 1\b"),
    "mid-survey": ("field_survey", r"survey: 20 of"),
}


@pytest.mark.slow(reason="one rehearsal (12 steps, 50-stop survey) killed with SIGKILL at three "
                         "moments and resumed after each, and once for the module the "
                         "uninterrupted one")
def test_rehearsal_killed_with_sigkill_resumes_to_the_uninterrupted_result(
        ros_isolation, tmp_path, short_params, uninterrupted):
    """Killed whole mid-mission, then (its resume) at the operator's prompt, then (the next
    resume) mid-survey: each ``--resume`` goes on from the checkpoints, and the last one ends
    with the uninterrupted run's measurements, configurations and survey."""
    runs = tmp_path / "runs"
    run = start_rehearsal(ros_isolation, runs, "--params-file", short_params, "--time-scale",
                          TIME_SCALE, *BUDGET, "-q", name="start_1")
    for number, (point, (node, line)) in enumerate(KILL_POINTS.items(), start=2):
        wait_for_log(run, node, line, 600, this_start=True)
        kill_all(run)
        folder = run.folder             # made by the first start, the same for every resume
        assert not (folder / "field_result.json").exists(), point
        run = start_rehearsal(ros_isolation, runs, "--resume", str(folder), "-q",
                              name=f"start_{number}")
    assert run.wait(900) == 0, run.stderr()[-4000:]
    assert run.folder == folder and (folder / f"bag_{len(KILL_POINTS) + 1}.mcap").is_file()
    assert _outcome(run) == uninterrupted
    measured = [int(s) for s in re.findall(r"measured step (\d+)", run.log("light_sensor"))]
    assert len(measured) == len(set(measured)), "a step was measured twice"


#: each field node killed alone, in turn, in one rehearsal: (victim module, the node whose
#: log names the moment, the line); in the order the moments come (SHORT re-places the
#: lights at steps 0, 7 and 11). While the Kobuki stand-in restarts no odometry comes: the
#: bridge stops the robot and the goal waits for the pose (pose_wait), then drives on. The
#: simulated sensor dies while the operator places the lights, when no stop is being measured:
#: killed mid-stop, the restarted sensor's readings join the first one's in that stop's buffer,
#: the same median but another spread (a run at 16:31 on a fresh clone: step 53's variance 27.4,
#: uninterrupted 1.0), which is the sensor's restart, not the node graph's
ONE_AT_A_TIME = (
    ("turtlebot_bridge_node", "light_sensor", r"measured step 2\b"),
    ("light_sensor_node", "light_sensor", r"measured step 4\b"),
    ("belief_node", "light_sensor", r"measured step 5\b"),
    ("planner_node", "light_sensor", r"measured step 6\b"),
    ("scripted_operator_node", "operator", r"request .*configuration 1\b"),
    ("placer_node", "light_sensor", r"measured step 9\b"),
    ("serial_lux_node", "light_sensor", r"measured step 10\b"),
    ("simulated_lux_node", "operator", r"request .*configuration 2\b"),
    ("recorder_node", "field_survey", r"survey: 10 of"),
    ("field_survey_node", "field_survey", r"survey: 20 of"),
    ("kobuki_standin_node", "field_survey", r"survey: 30 of"),
)


@pytest.mark.slow(reason="one rehearsal (12 steps, 50-stop survey) in which eleven nodes are "
                         "killed and restarted in turn")
def test_each_field_node_killed_alone_is_restarted_alone_and_the_run_ends_as_uninterrupted(
        ros_isolation, tmp_path, short_params, uninterrupted):
    """A node that dies is started again alone (the launcher says so in its log) and picks up
    from its checkpoint; the run goes on, ends by itself with exit 0 in its one start, and the
    result is the uninterrupted one."""
    from lightplace_ros.field_graph import FIELD_GRAPH, SCRIPTED_OPERATOR, STAND_INS
    names = {node.module.rsplit(".", 1)[1]: node.name
             for node in (*FIELD_GRAPH, *STAND_INS, SCRIPTED_OPERATOR)}
    run = start_rehearsal(ros_isolation, tmp_path / "runs", "--params-file", short_params,
                          "--time-scale", TIME_SCALE, *BUDGET, "-q")
    for victim, node, line in ONE_AT_A_TIME:
        wait_for_log(run, node, line, 600)
        kill_node(run, victim)
        wait_for_log(run, names[victim], rf"^\[launcher\] '{names[victim]}' exited with -9 "
                                         rf"\(SIGKILL\); restarted \(1 of 3\)$", 60)
    assert run.wait(900) == 0, run.stderr()[-4000:]
    # one start; the restarted recorder wrote its bag beside the first one
    assert sorted(p.name for p in run.folder.glob("bag_*.mcap")) == ["bag_1.1.mcap",
                                                                      "bag_1.mcap"]
    assert _outcome(run) == uninterrupted
    measured = [int(s) for s in re.findall(r"measured step (\d+)", run.log("light_sensor"))]
    assert len(measured) == len(set(measured)), "a step was measured twice"


@pytest.mark.slow(reason="a 12-step rehearsal answered from the operator page (113 s, 54 s of "
                         "CPU, at a load of 17-31)")
def test_a_rehearsal_is_operated_from_the_operator_page_to_the_end(ros_isolation, tmp_path,
                                                                   short_params):
    """Issue 28: the graph serves the operator page (``--operator web``); a client of the
    page's own HTTP interface (what its buttons send) confirms every request shown, and the
    run ends by itself."""
    import socket
    import threading
    import urllib.request
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    run = start_rehearsal(ros_isolation, tmp_path / "runs", "--params-file", short_params,
                          "--time-scale", TIME_SCALE, "--operator", "web", "--web-port",
                          str(port), "--no-survey", name="web")
    page = f"http://127.0.0.1:{port}"
    confirmed: list[int] = []
    done = threading.Event()

    def operator() -> None:
        """Read the page's live state; confirm each new request by the id it shows."""
        while not done.is_set():
            try:
                with urllib.request.urlopen(f"{page}/events", timeout=30) as events:
                    for raw in events:
                        line = raw.decode().strip()
                        if not line.startswith("data:"):
                            continue
                        request = json.loads(line[5:])["request"]
                        if request is None or request["config_id"] in confirmed:
                            continue
                        body = json.dumps({"action": "confirm", **{
                            k: request[k] for k in ("config_id", "step")}}).encode()
                        html = urllib.request.urlopen(page, timeout=10).read().decode()
                        token = re.search(r'name="lightplace-token" content="([^"]*)"', html)
                        answer = urllib.request.Request(f"{page}/answer", data=body, headers={
                            "Content-Type": "application/json",
                            "X-Lightplace-Token": token.group(1)})
                        with urllib.request.urlopen(answer, timeout=10) as reply:
                            assert json.loads(reply.read())["taken"]
                        confirmed.append(request["config_id"])
            except OSError:
                if run.proc.poll() is not None:
                    return
                done.wait(0.2)           # the page is not up yet, or restarted

    thread = threading.Thread(target=operator, daemon=True)
    thread.start()
    try:
        assert run.wait(600) == 0, run.stderr()[-4000:]
    finally:
        done.set()
    result = _result(run)
    reports = {r.step: r for r in bag_messages(run.folder, "/step_report")["/step_report"]}
    placed = [s for s, r in sorted(reports.items()) if r.reconfigured]
    assert confirmed == list(range(len(placed))) and len(placed) >= 2
    assert result["survey"] is False and result["config_id"] == reports[12].config_id
    assert f"operator page: http://127.0.0.1:{port}/" in run.stderr()
