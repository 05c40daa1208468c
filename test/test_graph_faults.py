"""Bad input and faults against the REAL node processes (issue 6, "Done means" point 2).

Every test runs its nodes through ``lightplace_ros.launcher.Launcher`` in its own ROS domain
(``ros_isolation``); the test process talks to them with its own rclpy context. Nothing waits
a fixed time: every wait is on a condition (a message, a count, a process state) with a
generous timeout.
"""
from __future__ import annotations

import json
import math
import os
import signal
import time
from contextlib import contextmanager
from dataclasses import asdict

import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import Point  # noqa: E402
from action_msgs.msg import GoalStatus  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from sensor_msgs.msg import Illuminance  # noqa: E402

from lightplace_msgs.action import ApplyConfiguration  # noqa: E402
from lightplace_msgs.msg import CellPose, LightConfiguration, Measurement, StepReport  # noqa: E402

from lightplace_ros import conversions  # noqa: E402
from lightplace_ros.core.mission import MissionSettings, run_mission  # noqa: E402
from lightplace_ros.core.light.scenario import make_scenario  # noqa: E402
from lightplace_ros.core.checkpoint import save_checkpoint  # noqa: E402
from lightplace_ros.graph import SIM_GRAPH, checkpoint_file, sim_graph_specs  # noqa: E402
from lightplace_ros.launcher import Launcher, NodeSpec  # noqa: E402

pytestmark = pytest.mark.timeout(240)

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
HISTORY = QoSProfile(depth=10000, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: generous: node start (imports, scenario) and discovery on a loaded 2-core machine
START_TIMEOUT = 60.0
MISSION_PARAMS = asdict(MissionSettings(level="A", env_seed=1, seed=0, steps=12))


# --- helpers -----------------------------------------------------------------------------------
class RosProbe:
    """This test's own rclpy node, in its own context, spun on demand."""

    def __init__(self, name: str):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)  # ROS_DOMAIN_ID etc. already set by ros_isolation
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, condition, timeout: float, launcher: Launcher | None = None,
                   what: str = "condition", watch: tuple[Launcher, ...] = ()) -> None:
        """Spin until ``condition()``; fail if a watched launcher's run ends first."""
        deadline = time.monotonic() + timeout
        watched = ((launcher,) if launcher is not None else ()) + tuple(watch)
        while not condition():
            for run in watched:
                if run.poll() is not None:
                    pytest.fail(f"graph ended while waiting for {what}: {run.result.message}\n"
                                f"{run.result.stderr_tail}")
            if time.monotonic() >= deadline:
                pytest.fail(f"{what} not met within {timeout:g} s")
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@contextmanager
def probe(name: str):
    p = RosProbe(name)
    try:
        yield p
    finally:
        p.close()


def _launcher(iso, specs, subdir: str | None = None) -> Launcher:
    run_dir = iso.run_dir / subdir if subdir else iso.run_dir
    return Launcher(specs, domain_id=iso.domain_id, run_dir=run_dir)


def _stamp_now(node, offset_s: float = 0.0):
    """The node clock's time plus ``offset_s`` seconds, as a message stamp."""
    return (node.get_clock().now() + Duration(nanoseconds=int(offset_s * 1e9))).to_msg()


# --- 1. light-sensor ingestion ------------------------------------------------------------------
def test_light_sensor_drops_bad_readings_counts_them_and_keeps_running(ros_isolation):
    scenario = make_scenario("A", 1, 0)
    world = scenario.world
    cell = int(world.free_cells[3])
    counts: dict[str, int] = {}
    measurements: list[Measurement] = []

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if "dropped readings" in status.name:
                counts.clear()
                counts.update({kv.key: int(kv.value) for kv in status.values})

    spec = NodeSpec(name="light_sensor", module="lightplace_ros.nodes.light_sensor_node",
                    parameters={"saturation": 1e5, "pose_timeout": 1.0})
    with _launcher(ros_isolation, [spec]) as launcher, probe("fault_probe_sensor") as p:
        raw = p.node.create_publisher(Illuminance, "light_sensor/raw", 10)
        pose_pub = p.node.create_publisher(CellPose, "robot_pose", LATCHED)
        config_pub = p.node.create_publisher(LightConfiguration, "light_configuration", LATCHED)
        p.node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics,
                                   QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        p.node.create_subscription(Measurement, "measurement", measurements.append, HISTORY)
        p.spin_until(lambda: (raw.get_subscription_count() >= 1
                              and pose_pub.get_subscription_count() >= 1
                              and config_pub.get_subscription_count() >= 1
                              and p.node.count_publishers("/diagnostics") >= 1
                              and p.node.count_publishers("measurement") >= 1),
                     START_TIMEOUT, launcher, "light_sensor node discovered")

        def reading(value: float, offset_s: float = 0.0) -> Illuminance:
            return Illuminance(header=conversions.header(_stamp_now(p.node, offset_s)),
                               illuminance=value, variance=0.0)

        # bad values: dropped at once, each counted under its reason
        for value in (math.nan, math.inf, -3.0, 1e5, 5e7):
            raw.publish(reading(value))
        p.spin_until(lambda: (counts.get("not finite") == 2 and counts.get("negative") == 1
                              and counts.get("saturated") == 2), 30.0, launcher,
                     "bad-value counts on /diagnostics")
        assert counts["no fresh pose"] == 0
        assert measurements == []
        p.spin_until(lambda: all(w in launcher.stderr("light_sensor") for w in (
            "dropped reading nan: not finite", "dropped reading -3.0: negative",
            "dropped reading 50000000.0: saturated")), 30.0, launcher, "warnings logged")
        assert "WARN" in launcher.stderr("light_sensor")

        # a valid value without any pose: dropped once the pose timeout has passed
        raw.publish(reading(12.0))
        p.spin_until(lambda: counts.get("no fresh pose") == 1, 30.0, launcher,
                     "reading without pose dropped")

        # a configuration is active, but the only pose is stale (5 s older than the reading)
        config_pub.publish(conversions.configuration_to_msg(
            _free_configuration(world), 0, 0, _stamp_now(p.node)))
        pose_pub.publish(conversions.cell_pose_to_msg(world, cell, 1, _stamp_now(p.node, -5.0)))
        raw.publish(reading(13.0))
        p.spin_until(lambda: counts.get("no fresh pose") == 2, 30.0, launcher,
                     "reading with a stale pose dropped")
        assert measurements == []

        # a valid reading with a fresh pose and an active configuration -> one Measurement
        stamp = _stamp_now(p.node)
        pose_pub.publish(conversions.cell_pose_to_msg(world, cell, 1, stamp))
        raw.publish(Illuminance(header=conversions.header(stamp), illuminance=42.5, variance=0.0))
        p.spin_until(lambda: len(measurements) >= 1, 30.0, launcher, "a Measurement")
        m = measurements[0]
        assert (m.step, m.config_id, m.cell, m.value, m.variance) == (1, 0, cell, 42.5, 1.0)
        assert counts == {"not finite": 2, "negative": 1, "saturated": 2, "no fresh pose": 2}
        assert launcher.running() == {"light_sensor": True}
        assert launcher.poll() is None
    assert "Traceback" not in launcher.stderr("light_sensor")


def _free_configuration(world):
    """A valid configuration: one half-bright light at a free cell centre."""
    from lightplace_ros.core.light.lighting import LightConfiguration as Config
    return Config(positions=world.cell_centres[world.free_cells[:1]], brightness=[0.5])


# --- 2. the simulator refuses invalid configurations --------------------------------------------
def test_sim_refuses_light_inside_obstacle(ros_isolation):
    world = make_scenario("A", 1, 0).world
    obstacle = world.obstacles[0]
    free = world.cell_centres[world.free_cells[0]]
    spec = NodeSpec(name="sim", module="lightplace_ros.nodes.sim_node", parameters=MISSION_PARAMS)
    with _launcher(ros_isolation, [spec]) as launcher, probe("fault_probe_sim") as p:
        client = ActionClient(p.node, ApplyConfiguration, "apply_configuration")
        p.spin_until(client.server_is_ready, START_TIMEOUT, launcher, "apply_configuration")

        def call(positions, brightness, config_id):
            """The goal's result; a refusal must also end the goal aborted."""
            goal = ApplyConfiguration.Goal(configuration=LightConfiguration(
                header=conversions.header(), config_id=config_id, step=0,
                positions=[Point(x=float(x), y=float(y)) for x, y in positions],
                brightness=[float(b) for b in brightness]))
            sent = client.send_goal_async(goal)
            p.spin_until(sent.done, 30.0, launcher, f"goal of configuration {config_id} accepted")
            assert sent.result().accepted
            future = sent.result().get_result_async()
            p.spin_until(future.done, 30.0, launcher, f"result of configuration {config_id}")
            outcome = future.result()
            expected = GoalStatus.STATUS_SUCCEEDED if outcome.result.accepted else \
                GoalStatus.STATUS_ABORTED
            assert outcome.status == expected, outcome.status
            return outcome.result

        refused = call([free, (obstacle.cx, obstacle.cy)], [0.5, 0.5], 7)
        assert refused.accepted is False
        assert "configuration 7 refused" in refused.message
        assert "light 2" in refused.message and "inside an obstacle" in refused.message
        assert f"{obstacle.cx:.3f}"[:4] in refused.message

        # malformed (NaN position, length mismatch): refused too, the simulator keeps serving
        nan = call([(math.nan, 1.0)], [0.5], 8)
        assert nan.accepted is False and "configuration 8 refused" in nan.message
        assert "finite" in nan.message
        mismatch = call([free, free], [0.5], 9)
        assert mismatch.accepted is False and "configuration 9 refused" in mismatch.message

        accepted = call([free], [0.5], 10)
        assert accepted.accepted is True
        assert accepted.applied.config_id == 10
        assert launcher.running() == {"sim": True}
        assert launcher.poll() is None
    assert "inside an obstacle" in launcher.stderr("sim")  # the refusal is logged as a warning
    assert "Traceback" not in launcher.stderr("sim")


# --- 3. invalid parameters stop a node at start ------------------------------------------------
@pytest.mark.parametrize("node, module, override, name", [
    ("sim", "sim_node", {"grid_nx": 12}, "grid_nx"),
    ("placer", "placer_node", {"steps": -3}, "steps"),
    ("belief", "belief_node", {"env_seed": -1}, "env_seed"),
    ("placer", "placer_node", {"fixed_brightness": 1.5}, "fixed_brightness"),
    ("light_sensor", "light_sensor_node", {"pose_timeout": -1.0}, "pose_timeout"),
])
def test_invalid_parameter_stops_node_with_exit_code_2(ros_isolation, node, module, override, name):
    params = {**MISSION_PARAMS, **override} if node != "light_sensor" else override
    spec = NodeSpec(name=node, module=f"lightplace_ros.nodes.{module}", parameters=params)
    launcher = _launcher(ros_isolation, [spec])
    with launcher:
        result = launcher.run(timeout=START_TIMEOUT)
    stderr = launcher.stderr(node)
    assert not result.ok and result.failed_node == node, result.message
    assert result.returncodes[node] == 2, stderr
    assert f"{node}: parameter error:" in stderr
    assert f"parameter '{name}'" in stderr and str(list(override.values())[0]) in stderr
    assert "Traceback" not in stderr


# --- 4. a node killed mid-mission and restarted ---------------------------------------------------
#: what a restarted node logs when it continues from its checkpoint
RESUMED = {"sim": "resuming at step", "planner": "resuming after the decision of step",
           "placer": "resuming after step"}


@pytest.mark.parametrize("victim", [name for name, _ in SIM_GRAPH] + ["mission_monitor"])
def test_node_killed_and_restarted_mission_completes_with_same_result(ros_isolation, victim,
                                                                      reference_mission):
    """Any one node of the sim graph, killed mid-mission and restarted, and the mission still
    ends exactly as in-process: the belief node rebuilds its belief from the replayed event
    history, the monitor its result; sim, planner and placer resume from their checkpoints;
    the light sensor gets the reading it missed again from the sim."""
    import numpy as np
    from lightplace_msgs.msg import BeliefState

    # re-configurations at steps 0, 4, 8, 12, 16; the kill comes after step 12, when the
    # beliefs of the first steps have left the belief topic's history (depth 10), so the
    # restarted planner cannot re-make its early decisions and must use its checkpoint
    settings = MissionSettings(level="A", env_seed=1, seed=0, steps=16, trigger="every",
                               trigger_param=4.0)  # float: the nodes declare it DOUBLE
    oracle = reference_mission(settings)      # one in-process run for all seven victims
    assert len(oracle["placement_steps"]) >= 3
    result_file = ros_isolation.run_dir / "result.json"
    specs = sim_graph_specs(settings, result_file)
    victim_spec = next(s for s in specs if s.name == victim)
    rest = [s for s in specs if s.name != victim]

    reports: dict[int, StepReport] = {}
    beliefs: list[dict] = [{}, {}]   # (step, config_id) -> BeliefState, before / after the kill
    generation = [0]

    def on_belief(msg: BeliefState) -> None:
        beliefs[generation[0]].setdefault((msg.step, msg.config_id), msg)

    if victim == "planner":   # a checkpoint of another run of the same mission: not adopted
        save_checkpoint(checkpoint_file(result_file, "planner"), {
            "run_start": [1, 2], "step": 3, "cell": 0, "navigator": {"queue": [], "rng": None}})
    graph = _launcher(ros_isolation, rest, "graph")
    first = _launcher(ros_isolation, [victim_spec], f"{victim}_1")
    second = None
    with graph, first, probe("fault_probe_mission") as p:
        p.node.create_subscription(StepReport, "step_report",
                                   lambda m: reports.setdefault(m.step, m), HISTORY)
        p.node.create_subscription(BeliefState, "belief", on_belief, QoSProfile(
            depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        # wait on the belief itself: its step report may arrive before it does (two topics)
        p.spin_until(lambda: any(step >= 12 for step, _ in beliefs[0]), 120.0, graph,
                     "a belief of step >= 12", watch=(first,))
        killed_after = max(step for step, _ in beliefs[0])
        assert killed_after < settings.steps, "the mission ended before the kill"
        if victim == "planner":
            assert "from another run; ignored" in first.stderr(victim)
        os.kill(first.pid(victim), signal.SIGKILL)
        first.stop()
        assert first.result.returncodes[victim] == -signal.SIGKILL
        generation[0] = 1

        second = _launcher(ros_isolation, [victim_spec], f"{victim}_2")
        with second:
            # the monitor ends the run: the restarted one, when it is the victim
            end, other = (second, graph) if victim == "mission_monitor" else (graph, second)
            p.spin_until(lambda: end.poll() is not None, 180.0, None,
                         "the mission to complete after the restart", watch=(other,))
            assert end.result.ok, end.result.message + "\n" + end.result.stderr_tail
            assert other.poll() is None
            if victim == "belief":
                # the rest of the mission can end before the probe has discovered the restarted
                # belief node; its beliefs' history (depth 10) still reaches back past the kill
                p.spin_until(lambda: any(key >= (killed_after, 0)
                                         for key in set(beliefs[0]) & set(beliefs[1])),
                             30.0, None, "the restarted belief's beliefs", watch=(second,))
        assert "Traceback" not in second.stderr(victim)

    assert max(reports) == settings.steps and killed_after < settings.steps
    if victim == "belief":
        # the restarted node rebuilt the same belief, bit for bit, for the events it had seen
        common = sorted(set(beliefs[0]) & set(beliefs[1]))
        assert common, (sorted(beliefs[0]), sorted(beliefs[1]))
        assert max(common) >= (killed_after, 0), "the restarted node did not rebuild the " \
            "state it had reached before the kill"
        for key in common:
            a, b = beliefs[0][key], beliefs[1][key]
            for field in ("mean", "std", "mean_unknown", "std_unknown", "std_configured"):
                assert np.array_equal(np.asarray(getattr(a, field)), np.asarray(getattr(b, field))), \
                    (key, field)
            assert a.log_likelihood_desired == b.log_likelihood_desired
    elif victim in RESUMED:
        assert RESUMED[victim] in second.stderr(victim)
    result = json.loads(result_file.read_text(encoding="utf-8"))
    assert result["path"] == oracle["path"]
    assert result["placement_steps"] == oracle["placement_steps"]
    assert result["final_rmse"] == pytest.approx(oracle["final_rmse"], abs=1e-9)
    assert result["rmse_per_step"] == pytest.approx(oracle["rmse_per_step"], abs=1e-9)


# --- 5. a goal lost at acceptance is sent again --------------------------------------------------
class DroppingRelay:
    """An action server in the probe that takes the first goal request it gets and never
    answers it (a request lost at acceptance), and passes every later goal on to the real
    server at ``target``."""

    def __init__(self, node, action_type, name: str, target: str):
        from rclpy.action import ActionServer

        relay = self
        self.received: list = []
        self.client = ActionClient(node, action_type, target)

        class Server(ActionServer):
            async def _execute_goal_request(self, request_header_and_message):
                # rclpy's handler of a goal request: on the first one, return before it answers
                relay.received.append(request_header_and_message[1].goal)
                if len(relay.received) > 1:
                    await super()._execute_goal_request(request_header_and_message)

        self.server = Server(node, action_type, name, self._execute)

    async def _execute(self, goal_handle):
        sent = await self.client.send_goal_async(goal_handle.request)
        outcome = await sent.get_result_async()
        if outcome.status == GoalStatus.STATUS_SUCCEEDED:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return outcome.result


def test_goals_lost_at_acceptance_are_sent_again_and_the_mission_is_unchanged(ros_isolation):
    """The first go_to_cell and the first apply_configuration goal are dropped before
    acceptance: planner and placer send them again after ``goal_acceptance_timeout`` and the
    mission ends exactly as in-process."""
    from dataclasses import replace

    from lightplace_msgs.action import GoToCell

    settings = MissionSettings(level="A", env_seed=1, seed=0, steps=4)
    oracle = run_mission(settings).to_json_dict(timings=False)
    result_file = ros_isolation.run_dir / "result.json"
    # the sim's servers move to sim/...; rcl remaps an action by its topics and services only
    moved = {f"{action}/_action/{part}": f"sim/{action}/_action/{part}"
             for action in ("go_to_cell", "apply_configuration")
             for part in ("send_goal", "cancel_goal", "get_result", "feedback", "status")}
    own = {"sim": {"remaps": moved},
           "planner": {"parameters": {"goal_acceptance_timeout": 1.0}},
           "placer": {"parameters": {"goal_acceptance_timeout": 1.0}}}
    specs = []
    for spec in sim_graph_specs(settings, result_file):
        change = own.get(spec.name, {})
        specs.append(replace(spec, parameters={**spec.parameters, **change.get("parameters", {})},
                             remaps={**spec.remaps, **change.get("remaps", {})}))
    with probe("fault_probe_relay") as p:
        moves = DroppingRelay(p.node, GoToCell, "go_to_cell", "sim/go_to_cell")
        lights = DroppingRelay(p.node, ApplyConfiguration, "apply_configuration",
                               "sim/apply_configuration")
        graph = _launcher(ros_isolation, specs)
        with graph:
            p.spin_until(lambda: graph.poll() is not None, 180.0, None, "the mission to end")
        assert graph.result.ok, graph.result.message + "\n" + graph.result.stderr_tail
    # each first goal came twice: dropped, then sent again, with the same content
    assert moves.received[0] == moves.received[1] and moves.received[0].step == 1
    assert lights.received[0] == lights.received[1]
    assert lights.received[0].configuration.config_id == 0
    assert "goal of step 1: not accepted within 1 s; sending it again" in graph.stderr("planner")
    assert "configuration 0: not accepted within 1 s; sending it again" in graph.stderr("placer")
    result = json.loads(result_file.read_text(encoding="utf-8"))
    assert result["path"] == oracle["path"]
    assert result["placement_steps"] == oracle["placement_steps"]
    assert result["rmse_per_step"] == pytest.approx(oracle["rmse_per_step"], abs=1e-9)


def test_sim_answers_a_repeated_step_without_moving_twice(ros_isolation):
    """A goal sent again (same step, same cell) succeeds without a second move or reading."""
    from lightplace_msgs.action import GoToCell

    scenario = make_scenario("A", 1, 0)
    cell = int(scenario.world.move_graph[scenario.start_cell][0])
    poses: list[CellPose] = []
    readings: list[Illuminance] = []
    # no light sensor here: the unmeasured reading would be re-sent, as to a restarted one
    spec = NodeSpec(name="sim", module="lightplace_ros.nodes.sim_node",
                    parameters={**MISSION_PARAMS, "reading_resend_period": 600.0})
    with _launcher(ros_isolation, [spec]) as launcher, probe("fault_probe_repeat") as p:
        p.node.create_subscription(CellPose, "robot_pose", poses.append, HISTORY)
        p.node.create_subscription(Illuminance, "light_sensor/raw", readings.append, 10)
        apply = ActionClient(p.node, ApplyConfiguration, "apply_configuration")
        move = ActionClient(p.node, GoToCell, "go_to_cell")
        p.spin_until(lambda: apply.server_is_ready() and move.server_is_ready() and poses
                     and p.node.count_publishers("light_sensor/raw") >= 1,
                     START_TIMEOUT, launcher, "sim servers")

        def outcome(client, goal):
            sent = client.send_goal_async(goal)
            p.spin_until(sent.done, 30.0, launcher, "goal accepted")
            done = sent.result().get_result_async()
            p.spin_until(done.done, 30.0, launcher, "goal result")
            return done.result().result

        light = conversions.configuration_to_msg(_free_configuration(scenario.world), 0, 0)
        assert outcome(apply, ApplyConfiguration.Goal(configuration=light)).accepted
        first = outcome(move, GoToCell.Goal(step=1, cell=cell))
        p.spin_until(lambda: len(readings) == 1, 30.0, launcher, "the step's reading")
        again = outcome(move, GoToCell.Goal(step=1, cell=cell))
        assert (first.success, first.message) == (True, "arrived")
        assert (again.success, again.message) == (True, "step 1 already done")
        p.spin_until(lambda: len(poses) == 2, 30.0, launcher, "the step's pose")
        assert [(m.step, m.cell) for m in poses] == [(0, scenario.start_cell), (1, cell)]
        assert len(readings) == 1
