"""The operator prompt as a person meets it (issue 14, "Done means" 1): the real ``lightplace
operator`` command in a pseudo-terminal that is its controlling terminal, a probe (or the real
placer) sending ``apply_configuration`` goals. Every wait is on a condition."""
from __future__ import annotations

import signal
import sys
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from action_msgs.msg import GoalStatus  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402

from lightplace_msgs.action import ApplyConfiguration  # noqa: E402
from lightplace_msgs.msg import LightConfiguration  # noqa: E402

from lightplace_ros import conversions  # noqa: E402
from lightplace_ros.core.light.lighting import LightConfiguration as Config  # noqa: E402
from lightplace_ros.core.light.scenario import make_scenario  # noqa: E402
from lightplace_ros.launcher import NodeSpec  # noqa: E402
from lightplace_ros.nodes.qos import HISTORY  # noqa: E402

from field_helpers import (FIELD_PARAMS, START_TIMEOUT, PtyOperator, RosProbe,  # noqa: E402
                           goal_outcome, launcher, send_goal)

pytestmark = pytest.mark.timeout(150)
WORLD = make_scenario("field", 1, 0).world
FREE = WORLD.cell_centres[WORLD.free_cells[[0, 40, 80, 120]]]
READY = "operator prompt ready"


def lightplace_operator(iso, subdir: str, *params: str) -> PtyOperator:
    """``lightplace operator --params-file params/field.yaml [-p ...]`` in its own terminal."""
    command = [str(Path(sys.executable).with_name("lightplace")), "operator",
               "--params-file", str(FIELD_PARAMS)]
    for param in params:
        command += ["-p", param]
    return PtyOperator(command, iso.env, iso.run_dir / subdir)


def request(positions, config_id: int = 0, step: int = 0) -> ApplyConfiguration.Goal:
    msg = conversions.configuration_to_msg(
        Config(positions=np.asarray(positions, dtype=float), brightness=np.ones(len(positions))),
        config_id, step)
    return ApplyConfiguration.Goal(configuration=msg)


@pytest.fixture
def probe():
    p = RosProbe("probe_operator_prompt")
    yield p
    p.close()


def _wait_ready(p: RosProbe, op: PtyOperator) -> None:
    p.spin_until(lambda: op.count(READY) == 1 or op.proc.poll() is not None, START_TIMEOUT,
                 "operator prompt started")
    assert op.proc.poll() is None, op.stderr()


def test_stray_keys_before_a_prompt_confirm_nothing(ros_isolation, probe):
    op = lightplace_operator(ros_isolation, "stray")
    try:
        _wait_ready(probe, op)
        op.send("y 0")                       # a whole answer while no prompt is open
        probe.spin_until(lambda: op.count("no configuration to confirm now: ignored 'y 0'") == 1,
                         20.0, "the stray answer reported as ignored")
        op.type("y 0")                       # and one not finished with Enter
        client = ActionClient(probe.node, ApplyConfiguration, "apply_configuration")
        handle = send_goal(probe, client, request(FREE))
        probe.spin_until(lambda: op.count("confirm configuration 0?") == 1, 20.0, "the prompt")
        result = handle.get_result_async()
        op.send("")      # Enter: would confirm if the keys typed before the prompt had survived
        probe.spin_until(lambda: op.count("type y 0, m N X Y or a") == 1, 20.0,
                         "the empty answer refused")
        assert not result.done()
        op.send("y")                         # not explicit: the id is part of the answer
        probe.spin_until(lambda: op.count("not confirmed: type y 0") == 1, 20.0, "bare y refused")
        assert not result.done()
        op.send("a")
        status, outcome = goal_outcome(probe, handle, 20.0, "the abort")
        assert status == GoalStatus.STATUS_ABORTED and not outcome.accepted
        assert outcome.message == "aborted by the operator"
        # the prompt shows the configuration id and every light
        assert "=== configuration 0 (step 0): place 4 lights ===" in op.output
        for number, (x, y) in enumerate(FREE, 1):
            assert f"light {number}: x = {x:.2f} m, y = {y:.2f} m" in op.output
    finally:
        op.close()


def test_p_response_timeout_is_honoured_with_the_params_file(ros_isolation, probe):
    op = lightplace_operator(ros_isolation, "timeout", "response_timeout:=2.0")
    try:
        _wait_ready(probe, op)
        client = ActionClient(probe.node, ApplyConfiguration, "apply_configuration")
        handle = send_goal(probe, client, request(FREE))
        status, outcome = goal_outcome(probe, handle, 60.0, "the timeout")
        assert status == GoalStatus.STATUS_ABORTED and not outcome.accepted
        assert outcome.message == "operator did not confirm within 2 s"
        assert "(2 s left)" in op.output and "(600 s left)" not in op.output
    finally:
        op.close()


def test_a_light_inside_an_obstacle_cannot_be_confirmed(ros_isolation, probe):
    box = WORLD.obstacles[0]
    positions = FREE.copy()
    positions[1] = (box.cx, box.cy)
    col, row = WORLD.col_row(WORLD.nearest_cell(positions[1]))
    op = lightplace_operator(ros_isolation, "obstacle")
    try:
        _wait_ready(probe, op)
        client = ActionClient(probe.node, ApplyConfiguration, "apply_configuration")
        handle = send_goal(probe, client, request(positions, config_id=3, step=5))
        probe.spin_until(lambda: op.count("confirm configuration 3?") == 1, 20.0, "the prompt")
        # the map keeps the obstacle mark under the label; the list says what is wrong
        map_row = next(line for line in op.output.splitlines() if line.startswith(f"{row:3d}   "))
        assert map_row[6 + 3 * col:8 + 3 * col] == "#2", map_row
        assert "light 2: x = " in op.output and "INSIDE AN OBSTACLE: cannot stand there" in op.output
        result = handle.get_result_async()
        op.send("y 3")
        probe.spin_until(lambda: op.count("cannot confirm: light 2 inside an obstacle") == 1,
                         20.0, "confirmation refused")
        assert not result.done()
        op.send(f"m 1 {box.cx:.3f} {box.cy:.3f}")          # m refuses the same kind of spot
        probe.spin_until(lambda: op.count("not accepted: light 1") == 1, 20.0, "move refused")
        free = [float(f"{v:.2f}") for v in WORLD.cell_centres[WORLD.free_cells[60]]]
        op.send(f"m 2 {free[0]} {free[1]}")
        probe.spin_until(lambda: op.count("light 2 now at") == 1, 20.0, "move accepted")
        op.send("y 3")
        status, outcome = goal_outcome(probe, handle, 20.0, "the confirmation")
        assert status == GoalStatus.STATUS_SUCCEEDED and outcome.accepted
        applied = conversions.configuration_from_msg(outcome.applied)
        assert applied.positions[1].tolist() == free
        applied.validate(WORLD)                            # every light stands somewhere free
    finally:
        op.close()


@pytest.mark.parametrize("stop", ["ctrl-c", "sigterm"])
def test_stopping_the_prompt_aborts_the_goal_and_the_placer_asks_again(ros_isolation, probe,
                                                                        stop):
    """The real placer asks for configuration 0; the prompt is stopped mid-prompt: the goal ends
    aborted with the reason, the placer asks again and the next prompt's answer is applied."""
    placer = NodeSpec(name="placer", module="lightplace_ros.nodes.placer_node",
                      params_file=str(FIELD_PARAMS), parameters={"steps": 4})
    configs: list[LightConfiguration] = []
    probe.node.create_subscription(LightConfiguration, "light_configuration", configs.append,
                                   HISTORY)
    with launcher(ros_isolation, [placer], "placer") as run:
        first = lightplace_operator(ros_isolation, "first")
        try:
            probe.spin_until(lambda: first.count("confirm configuration 0?") == 1, START_TIMEOUT,
                             "the placer's request on the prompt", [run])
            if stop == "ctrl-c":
                first.type("\x03")
            else:
                first.proc.send_signal(signal.SIGTERM)
            probe.spin_until(lambda: first.proc.poll() is not None, 60.0, "the prompt to exit")
            # the contract of docs/reference/behaviour.md: 130 after Ctrl-C, 143 after SIGTERM
            assert first.proc.returncode == (130 if stop == "ctrl-c" else 143), first.stderr()
            assert "configuration 0 is NOT applied" in first.output
            probe.spin_until(lambda: "asking again" in run.stderr("placer"), 60.0,
                             "the placer's answer to the abort", [run])
            assert ("configuration 0 aborted unanswered (operator prompt stopped (the operator "
                    "prompt was stopped) before an answer); asking again") in run.stderr("placer")
            assert configs == []
        finally:
            first.close()
        second = lightplace_operator(ros_isolation, "second")
        try:
            probe.spin_until(lambda: second.count("confirm configuration 0?") == 1, START_TIMEOUT,
                             "the request asked again", [run])
            second.send("y 0")
            probe.spin_until(lambda: len(configs) == 1, 30.0, "configuration 0 applied", [run])
            assert configs[0].config_id == 0
            assert "mission paused" not in run.stderr("placer")
        finally:
            second.close()
    assert "Traceback" not in first.stderr() + second.stderr()
