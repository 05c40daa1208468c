"""The shipped displays show what the graphs publish (issue 28, "Done means" 4): every topic and
type the RViz config (``rviz/lightplace.rviz``) and the Foxglove layout
(``foxglove/lightplace.json``) name is published by a node of the sim graph and by a node of the
field graph. What a node publishes is read from its code (every ``create_publisher(Type,
"topic", ...)`` call in its module and in the ``lightplace_ros.nodes`` helpers it imports), so
the table cannot drift from the nodes."""
from __future__ import annotations

import ast
import importlib.util
import json
from pathlib import Path

import pytest
import yaml

from lightplace_ros.field_graph import FieldOptions, field_nodes
from lightplace_ros.graph import SIM_GRAPH

ROOT = Path(__file__).resolve().parents[1]
RVIZ = ROOT / "rviz" / "lightplace.rviz"
FOXGLOVE = ROOT / "foxglove" / "lightplace.json"
#: the message type an RViz display class shows
RVIZ_TYPES = {"rviz_default_plugins/Map": "nav_msgs/msg/OccupancyGrid",
              "rviz_default_plugins/MarkerArray": "visualization_msgs/msg/MarkerArray",
              "rviz_default_plugins/Pose": "geometry_msgs/msg/PoseStamped",
              "rviz_default_plugins/Path": "nav_msgs/msg/Path"}


def _source(module: str) -> ast.Module:
    return ast.parse(Path(importlib.util.find_spec(module).origin).read_text())


def _message_types(tree: ast.Module) -> dict[str, str]:
    """Local name -> ``pkg/msg/Type`` of the message classes a module imports."""
    names = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.endswith(".msg"):
            for alias in node.names:
                names[alias.asname or alias.name] = f"{node.module.replace('.', '/')}/{alias.name}"
    return names


def published(node_name: str, module: str) -> dict[str, str]:
    """Topic -> type of every publisher the node's code creates."""
    tree = _source(module)
    trees = [tree] + [_source(n.module) for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
                      and n.module and n.module.startswith("lightplace_ros.nodes.")]
    out = {}
    for t in trees:
        types = _message_types(t)
        for call in ast.walk(t):
            if (isinstance(call, ast.Call) and isinstance(call.func, ast.Attribute)
                    and call.func.attr == "create_publisher" and len(call.args) >= 2
                    and isinstance(call.args[0], ast.Name) and isinstance(call.args[1], ast.Constant)):
                topic = call.args[1].value
                topic = (f"/{node_name}/{topic[2:]}" if topic.startswith("~/")
                         else "/" + topic.lstrip("/"))
                out[topic] = types[call.args[0].id]
    return out


def graph_topics(nodes) -> dict[str, str]:
    topics = {}
    for name, module in nodes:
        topics.update(published(name, module))
    return topics


GRAPHS = {"sim": graph_topics(SIM_GRAPH),
          "field": graph_topics((n.name, n.module) for n in field_nodes(FieldOptions()))}


def rviz_topics() -> dict[str, str]:
    config = yaml.safe_load(RVIZ.read_text())
    return {d["Topic"]["Value"]: RVIZ_TYPES[d["Class"]]
            for d in config["Visualization Manager"]["Displays"] if "Topic" in d}


def foxglove_topics() -> dict[str, str | None]:
    """Topic -> the field a panel plots of it (None: the whole message)."""
    layout = json.loads(FOXGLOVE.read_text())["configById"]
    topics: dict[str, str | None] = {}
    for panel, config in layout.items():
        kind = panel.split("!")[0]
        if kind == "3D":
            topics.update({t: None for t in config["topics"]})
        elif kind == "DiagnosticSummary":
            topics[config["topicToRender"]] = None
        elif kind == "RawMessages":
            topics[config["topicPath"]] = None
        elif kind == "Plot":
            for path in config["paths"]:
                topic, field = path["value"].rsplit(".", 1)
                topics[topic] = field
        else:
            raise AssertionError(f"panel {panel}: add how this test reads it")
    return topics


@pytest.mark.parametrize("graph", sorted(GRAPHS))
def test_rviz_topics_and_types_are_published(graph):
    topics = GRAPHS[graph]
    for topic, type_name in rviz_topics().items():
        assert topics.get(topic) == type_name, f"{graph} graph: {topic} ({type_name})"


@pytest.mark.parametrize("graph", sorted(GRAPHS))
def test_foxglove_topics_and_fields_are_published(graph):
    from lightplace_ros.nodes.recorder_node import message_class
    topics = GRAPHS[graph]
    for topic, field in foxglove_topics().items():
        assert topic in topics, f"{graph} graph does not publish {topic}"
        if field is not None:
            assert field in message_class(topics[topic]).get_fields_and_field_types(), (
                f"{topic} ({topics[topic]}) has no field {field}")


def test_the_layouts_show_every_part_of_the_mission():
    wanted = {"/desired_map", "/belief/mean_map", "/belief/std_map", "/belief/error_map",
              "/obstacles", "/lights", "/robot/pose", "/path", "/planned_path", "/measured_cells"}
    assert wanted <= set(rviz_topics())
    assert wanted | {"/diagnostics", "/step_report"} <= set(foxglove_topics())


def test_setup_installs_the_layouts():
    setup = (ROOT / "setup.py").read_text()
    assert 'glob("rviz/*.rviz")' in setup and 'glob("foxglove/*.json")' in setup
    assert RVIZ.suffix == ".rviz" and FOXGLOVE.suffix == ".json"
