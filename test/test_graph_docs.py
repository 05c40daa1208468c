"""The node graph's docs (issue 30): the interface snapshot, the figures and the SROS2 policies.

(a) the committed ``docs/reference/graph_interfaces.json`` holds what a running sim graph has
    (so it cannot drift), and the ROS-internal interfaces it leaves out are ones the policy's
    rules grant; (b) the figure drawn from it names every node, topic and action of the sim
    graph, and the committed SVGs are the ones drawn from it; (c) each policy allows exactly
    what each node uses, plus the internal rules, and the committed files are the generated.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from lightplace_ros import ros_env
from lightplace_ros.docs_gen import graph_interfaces, node_graph_figure, sros2_policy

pytestmark = pytest.mark.timeout(240)

REGENERATE = "run `python -m lightplace_ros.docs_gen` (or the module named) and commit the result"


def _differences(expected: dict, actual: dict) -> list[str]:
    """Node/kind pairs that differ, with what is missing and what is new."""
    lines = []
    for node in sorted(set(expected) | set(actual)):
        for kind in graph_interfaces.KINDS:
            old = expected.get(node, {}).get(kind, {})
            new = actual.get(node, {}).get(kind, {})
            if old != new:
                lines.append(f"{node} {kind}: running graph has {sorted(set(new) - set(old))} "
                             f"more, {sorted(set(old) - set(new))} fewer, types "
                             f"{ {k: new[k] for k in set(old) & set(new) if old[k] != new[k]} }")
    return lines


def test_snapshot_matches_the_running_sim_graph(ros_isolation):
    internal: dict = {}
    running = graph_interfaces.capture_graph("sim", ros_isolation.domain_id,
                                             ros_isolation.run_dir, internal)
    committed = graph_interfaces.load()["sim"]
    assert running == committed, (
        f"{graph_interfaces.OUTPUT.name} is stale ({graph_interfaces.COMMAND}; {REGENERATE}):\n"
        + "\n".join(_differences(committed, running)))
    # what it left out is what every node has, and the policy's rules grant it
    granted = sros2_policy.allowed(sros2_policy.policy({n: {k: {} for k in graph_interfaces.KINDS}
                                                        for n in internal}))
    for node, kinds in internal.items():
        rules = set().union(*granted[node].values())
        made = {name for role in kinds.values() for name in role if "/_action/" not in name}
        assert made and made <= rules, f"{node}: {sorted(made - rules)} not granted by the rules"


def _svg_words(path) -> set[str]:
    """Every whitespace-separated word of the SVG's text elements."""
    words = set()
    for element in ET.parse(path).iter():
        if element.tag.endswith("text"):
            words.update("".join(element.itertext()).split())
    return words


def test_figure_names_every_node_topic_and_action(tmp_path):
    data = graph_interfaces.load()
    sim = data["sim"]
    path = tmp_path / "node_graph.svg"
    node_graph_figure.save(node_graph_figure.draw(sim, "sim"), path)
    words = _svg_words(path)
    names = set(sim) | {name for kinds in sim.values() for kind in
                        ("publishers", "subscriptions", "action_servers", "action_clients",
                         "services", "clients")
                        for name in kinds[kind]}
    assert len(sim) == 6 and "/go_to_cell" in names and "/measurement" in names
    assert names <= words, f"the figure does not name {sorted(names - words)}"
    for graph, committed in node_graph_figure.OUTPUTS.items():
        fresh = tmp_path / committed.name
        node_graph_figure.save(node_graph_figure.draw(data[graph], node_graph_figure.TITLES[graph],
                                                      data["rehearsal_only"]), fresh)
        assert committed.read_text() == fresh.read_text(), \
            f"{committed.name} is stale ({node_graph_figure.COMMAND}; {REGENERATE})"


def _expected_grants(kinds: dict, node: str) -> dict[str, set[str]]:
    """What a node's profile must allow, computed from the JSON and the internal rules
    independently of the generator's element building."""
    grants: dict[str, set[str]] = {}
    for kind, (_, _, permission) in sros2_policy.PERMISSIONS.items():
        grants.setdefault(permission, set()).update(kinds[kind])
    internal = {"publish": {"/rosout", "/parameter_events"}, "subscribe": {"/parameter_events"},
                "reply": {f"/{node}/{s}" for s in graph_interfaces.INTERNAL_SERVICES},
                "request": {f"/{node}/{s}" for s in graph_interfaces.INTERNAL_SERVICES
                            if s != "get_type_description"}}
    for permission, names in internal.items():
        grants[permission] |= names
    return {permission: names for permission, names in grants.items() if names}


@pytest.mark.parametrize("graph", graph_interfaces.GRAPHS)
def test_policy_allows_exactly_what_each_node_uses(graph):
    data = graph_interfaces.load()
    path = sros2_policy.OUTPUTS[graph]
    assert path.read_text() == sros2_policy.render(
        sros2_policy.policy(data[graph], data["rehearsal_only"])), \
        f"{path.name} is stale ({sros2_policy.COMMAND}; {REGENERATE})"
    root = ET.parse(path).getroot()
    assert root.get("version") == "0.2.0"
    enclaves = {e.get("path"): e for e in root.iter("enclave")}
    assert set(enclaves) == {f"/lightplace/{node}" for node in data[graph]}
    allowed = sros2_policy.allowed(root)
    assert set(allowed) == set(data[graph])
    for node, kinds in data[graph].items():
        assert allowed[node] == _expected_grants(kinds, node), node


def test_resolve_follows_sros2_permissions_template():
    assert sros2_policy.resolve("rosout", "planner") == "/rosout"
    assert sros2_policy.resolve("~/get_parameters", "planner") == "/planner/get_parameters"
    assert sros2_policy.resolve("/belief", "planner", "/robot") == "/belief"
    assert sros2_policy.resolve("belief", "planner", "/robot") == "/robot/belief"


def test_every_launched_process_runs_in_its_nodes_enclave(ros_isolation):
    """The pip launcher starts each node process with ``ROS_SECURITY_ENCLAVE_OVERRIDE`` set to
    the enclave its policy profile has (what a spec's own env says wins)."""
    import sys

    from lightplace_ros.launcher import Launcher, NodeSpec
    show = ("import os, time; print(os.environ['ROS_SECURITY_ENCLAVE_OVERRIDE'], flush=True); "
            "time.sleep(120)")   # the child lives until the launcher stops it
    specs = [NodeSpec(name="planner", command=[sys.executable, "-c", show]),
             NodeSpec(name="placer", command=[sys.executable, "-c", show],
                      env={"ROS_SECURITY_ENCLAVE_OVERRIDE": "/elsewhere/placer"})]
    with Launcher(specs, domain_id=ros_isolation.domain_id, run_dir=ros_isolation.run_dir) as run:
        run.wait_for(lambda: all(run.stdout(s.name).strip() for s in specs), timeout=60)
        assert run.stdout("planner").strip() == "/lightplace/planner"
        assert run.stdout("placer").strip() == "/elsewhere/placer"
    data = graph_interfaces.load()
    policy_enclaves = {e.get("path") for e in ET.parse(sros2_policy.OUTPUTS["field"]).getroot()
                       .iter("enclave")}
    assert {ros_env.enclave(node) for node in data["field"]} == policy_enclaves


@pytest.mark.parametrize("launch_file", ["field.launch.py", "sim.launch.py"])
def test_launch_files_give_every_node_its_enclave(launch_file):
    """Every ``Node(...)`` of the launch files passes ``ros_arguments=['--enclave',
    enclave(<its name>)]`` (read from the source: the launch package is not on PyPI)."""
    import ast
    tree = ast.parse((graph_interfaces.ROOT / "launch" / launch_file).read_text())
    nodes = [call for call in ast.walk(tree) if isinstance(call, ast.Call)
             and getattr(call.func, "id", None) == "Node"]
    assert nodes
    for call in nodes:
        keywords = {k.arg: k.value for k in call.keywords}
        assert "ros_arguments" in keywords, ast.unparse(call)
        arguments = ast.unparse(keywords["ros_arguments"])
        assert arguments.startswith("['--enclave', enclave("), arguments
        name = ast.unparse(keywords["name"])
        assert arguments == f"['--enclave', enclave({name})]", (arguments, name)
