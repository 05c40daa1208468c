"""``-p`` beats ``--params-file`` for every node (issue 14), as the documented field command
``lightplace operator --params-file params/field.yaml -p response_timeout:=5.0`` needs.

Every node of setup.py (and the operator prompt) starts with a params file holding a
node-specific value of one of its parameters and ``-p`` giving another; the node must report
the ``-p`` value through its parameter service. Each node runs in its own namespace so that they
do not start a mission together. Plus the shared parsing of ``-p`` on its own.
"""
from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest
import yaml

rclpy = pytest.importorskip("rclpy")

from rcl_interfaces.srv import GetParameters  # noqa: E402
from rclpy.parameter import Parameter, parameter_value_to_python  # noqa: E402

from lightplace_ros.launcher import Launcher, NodeSpec  # noqa: E402
from lightplace_ros.nodes._spin import command_line_parameters  # noqa: E402

from field_helpers import START_TIMEOUT, RosProbe  # noqa: E402

pytestmark = pytest.mark.timeout(600)
#: seventeen node processes start at once (imports, scenarios) on a shared 2-core machine
STARTUP_TIMEOUT = 5 * START_TIMEOUT
ROOT = Path(__file__).resolve().parents[1]

#: node module -> (parameter, value in the params file, value given with -p, other file entries)
CASES = {
    "smoke_talker": ("rate_hz", 2.0, 3.0, {}),
    "smoke_listener": ("timeout_s", 100.0, 200.0, {"exit_when_done": False}),
    "sim_node": ("steps", 50, 40, {}),
    "light_sensor_node": ("pose_timeout", 1.0, 2.5, {}),
    "belief_node": ("steps", 50, 40, {}),
    "planner_node": ("steps", 50, 40, {}),
    "placer_node": ("steps", 50, 40, {}),
    "mission_monitor_node": ("steps", 50, 40,
                             {"result_file": "/tmp/lightplace_precedence_monitor.json"}),
    "recorder_node": ("flush_period", 1.0, 2.0, {}),
    "turtlebot_bridge_node": ("goal_timeout", 30.0, 20.0, {}),
    "kobuki_standin_node": ("rate_hz", 50.0, 40.0, {}),
    "serial_lux_node": ("silence_timeout", 2.0, 3.0, {"device": "/nonexistent/ttyACM9"}),
    "operator_prompt": ("response_timeout", 600.0, 5.0, {}),
    "field_survey_node": ("goal_acceptance_timeout", 5.0, 3.0,
                          {"result_file": "/tmp/lightplace_precedence_result.json"}),
    "simulated_lux_node": ("rate_hz", 50.0, 40.0,
                           {"device_link": "/tmp/lightplace_precedence_lux"}),
    "scripted_operator_node": ("delay", 2.0, 3.0, {}),
    "foxglove_bridge_node": ("port", 8765, 0, {}),
}


def _setup_nodes() -> set[str]:
    """The node modules setup.py installs as executables (its NODES literal)."""
    tree = ast.parse((ROOT / "setup.py").read_text(encoding="utf-8"))
    nodes = next(ast.literal_eval(statement.value) for statement in tree.body
                 if isinstance(statement, ast.Assign) and statement.targets[0].id == "NODES")
    return {target.split(":")[0].rsplit(".", 1)[1] for target in nodes.values()}


def test_every_node_is_covered():
    assert _setup_nodes() | {"operator_prompt"} == set(CASES)


def test_command_line_parameters_reads_p_after_ros_args():
    argv = ["prog", "x", "-p", "ignored:=1", "--ros-args", "-r", "__node:=n", "--params-file",
            "f.yaml", "-p", "rate:=2.5", "--param", "name:=text", "-p", "other:n:=3",
            "-p", "rate:=4", "--", "-p", "after:=1"]
    assert {p.name: p.value for p in command_line_parameters(argv)} == {"rate": 4, "name": "text"}
    assert [p.type_ for p in command_line_parameters(argv)] == [Parameter.Type.INTEGER,
                                                                 Parameter.Type.STRING]


#: runs a module as ``python -m`` would, with stdin a pipe whose write end stays open
_OPEN_STDIN = ("import os, runpy; read_end, _write_end = os.pipe(); os.dup2(read_end, 0); "
               "runpy.run_module({!r}, run_name='__main__', alter_sys=True)")


def test_p_overrides_the_params_file_for_every_node(ros_isolation, tmp_path):
    # a "/**" section first, as in params/field.yaml: rcl merges -p into it, and a section of
    # the node's own that comes after it used to win
    file_entries = {"/**": {"ros__parameters": {"use_sim_time": False}}}
    specs = []
    for module, (name, in_file, on_command_line, others) in CASES.items():
        node = module.removesuffix("_node")
        file_entries[f"/{node}_ns/{node}"] = {"ros__parameters": {name: in_file, **others}}
        package = "lightplace_ros" if module == "operator_prompt" else "lightplace_ros.nodes"
        extra = {"output": str(tmp_path / "bag.mcap")} if module == "recorder_node" else {}
        # the prompt ends at once on a closed input (the launcher's stdin is /dev/null): give
        # it a pipe nobody closes
        start = (dict(command=(sys.executable, "-c", _OPEN_STDIN.format(f"{package}.{module}")))
                 if module == "operator_prompt" else dict(module=f"{package}.{module}"))
        specs.append(dict(name=node, **start,
                          params_file=str(tmp_path / "params.yaml"),
                          parameters={name: on_command_line, **extra},
                          remaps={"__ns": f"/{node}_ns"}))
    # the file first: a NodeSpec checks that its params file exists
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(file_entries), encoding="utf-8")
    specs = [NodeSpec(**spec) for spec in specs]
    values = {}
    with Launcher(specs, domain_id=ros_isolation.domain_id,
                  run_dir=ros_isolation.run_dir) as run:
        p = RosProbe("probe_parameters")
        try:
            for module, (name, _, on_command_line, _) in CASES.items():
                node = module.removesuffix("_node")
                client = p.node.create_client(GetParameters, f"/{node}_ns/{node}/get_parameters")
                p.spin_until(client.service_is_ready, STARTUP_TIMEOUT, f"{node}'s parameters",
                             [run])
                future = client.call_async(GetParameters.Request(names=[name]))
                p.spin_until(future.done, 30.0, f"{node}'s {name}", [run])
                values[module] = parameter_value_to_python(future.result().values[0])
        finally:
            p.close()
    assert values == {module: case[2] for module, case in CASES.items()}
