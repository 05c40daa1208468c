"""The parameters each node really declares, read from the node: the child process of ``nodes``.

``python -m lightplace_ros.docs_gen.node_descriptors MODULE...`` puts itself on an isolated ROS
domain (``graph_interfaces.isolate_this_process``), constructs each node program's node in one
rclpy context, and prints one JSON object: per module, the node's name and every parameter its
constructor declared, in declaration order, with the default it declared it with (recorded from
its ``declare_parameter`` calls: a value the command line sets does not change it) and the
``ParameterDescriptor`` the node reports (``Node.describe_parameters``, what the node's
``describe_parameters`` service answers). The parameters every rclpy node declares itself
(``use_sim_time``, ...) are left out.

A few nodes need a parameter to start at all or would touch the machine (a bag, a result file,
a serial device, a port): ``OVERRIDES`` points those at a temporary folder or port 0. Node output
goes to stderr; stdout is the JSON.
"""
from __future__ import annotations

import contextlib
import importlib
import inspect
import json
import sys
import tempfile
from pathlib import Path

#: the operator prompt's node is made by a factory (its front end is the terminal or the page)
OPERATOR_MODULE = "lightplace_ros.operator_prompt"
#: module -> parameter -> value given (``{tmp}`` is a temporary folder)
OVERRIDES = {
    "lightplace_ros.nodes.recorder_node": {"output": "{tmp}/run.mcap", "mission_metadata": True},
    "lightplace_ros.nodes.mission_monitor_node": {"result_file": "{tmp}/result.json"},
    "lightplace_ros.nodes.field_survey_node": {"result_file": "{tmp}/field_result.json"},
    "lightplace_ros.nodes.serial_lux_node": {"device": "{tmp}/no_device"},
    "lightplace_ros.nodes.simulated_lux_node": {"device_link": "{tmp}/lux_sensor"},
    "lightplace_ros.nodes.foxglove_bridge_node": {"port": 0},
}
_TYPES = {0: "not set", 1: "bool", 2: "integer", 3: "double", 4: "string", 5: "byte[]",
          6: "bool[]", 7: "integer[]", 8: "double[]", 9: "string[]"}


def _factory(module_name: str):
    """What makes the module's node: its Node subclass (the operator prompt's factory, without
    a front end: nothing here prompts)."""
    from rclpy.node import Node
    module = importlib.import_module(module_name)
    if module_name == OPERATOR_MODULE:
        return lambda **options: module._make_node(front_factory=lambda _node: None, **options)
    classes = [c for c in vars(module).values() if inspect.isclass(c) and issubclass(c, Node)
               and c.__module__ == module_name]
    if len(classes) != 1:
        raise RuntimeError(f"{module_name}: expected one Node class, found {len(classes)}")
    return classes[0]


def _range(ranges) -> list | None:
    return [ranges[0].from_value, ranges[0].to_value, ranges[0].step] if ranges else None


def _plain(value):
    """A declared default as JSON (None for a parameter declared with a type only)."""
    from rclpy.parameter import Parameter
    if isinstance(value, Parameter.Type):
        return None
    return list(value) if isinstance(value, (list, tuple)) else value


def describe(module_name: str, tmp: Path, declared: list, rclpy_own: set[str]) -> dict:
    """Construct the module's node, read its parameters and destroy it."""
    from rclpy.parameter import Parameter
    overrides = [Parameter(name, value=value.format(tmp=tmp) if isinstance(value, str) else value)
                 for name, value in OVERRIDES.get(module_name, {}).items()]
    declared.clear()
    node = _factory(module_name)(parameter_overrides=overrides)
    try:
        defaults = {name: (has, value) for name, has, value in declared}
        names = [name for name in defaults if name not in rclpy_own]
        parameters = []
        for name, d in zip(names, node.describe_parameters(names)):
            has_default, default = defaults[name]
            parameters.append({
                "name": name, "type": _TYPES.get(d.type, str(d.type)),
                "default": _plain(default), "has_default": has_default,
                "description": d.description, "constraints": d.additional_constraints,
                "read_only": d.read_only, "dynamic_typing": d.dynamic_typing,
                "floating_point_range": _range(d.floating_point_range),
                "integer_range": _range(d.integer_range)})
        return {"node": node.get_name(), "parameters": parameters}
    finally:
        node.destroy_node()


def main(argv: list[str] | None = None) -> int:
    modules = list(sys.argv[1:] if argv is None else argv)
    tmp = Path(tempfile.mkdtemp(prefix="lightplace_docs_nodes_"))
    from lightplace_ros.docs_gen.graph_interfaces import isolate_this_process
    isolate_this_process(tmp / "ros")
    import rclpy
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    declared: list = []
    original = Node.declare_parameter

    def recording(self, name, value=None, descriptor=None, ignore_override=False):
        declared.append((name, not isinstance(value, Parameter.Type) and value is not None, value))
        return original(self, name, value, descriptor, ignore_override)

    Node.declare_parameter = recording
    rclpy.init(args=[])
    try:
        with contextlib.redirect_stdout(sys.stderr):   # what the nodes print at start
            bare = Node("lightplace_docs_probe")
            rclpy_own = set(bare._parameters)
            bare.destroy_node()
            # the operator prompt first: it refuses to start beside another server of
            # apply_configuration (the sim's, the scripted operator's), even a destroyed one
            # discovery still lists
            first = sorted(modules, key=lambda module: module != OPERATOR_MODULE)
            described = {module: describe(module, tmp, declared, rclpy_own) for module in first}
            result = {module: described[module] for module in modules}
    finally:
        rclpy.try_shutdown()
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
