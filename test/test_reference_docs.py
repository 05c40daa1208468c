"""The generated reference pages are current: regenerated, they equal the committed ones.

``docs/reference/commands.md`` (from the ``lightplace`` parsers and cli docstrings) and
``docs/reference/nodes.md`` (from the nodes' own parameter descriptors, read from nodes
constructed in a child process, and ``graph_interfaces.json``) are regenerated into a temporary
folder and compared with the committed files.
"""
from __future__ import annotations

import difflib
import json

import pytest

from lightplace_ros.docs_gen import commands, nodes
from lightplace_ros.docs_gen.markdown import ROOT

pytestmark = pytest.mark.timeout(120)


def _check_current(tmp_path, committed, text: str) -> None:
    regenerated = tmp_path / committed.name
    regenerated.write_text(text, encoding="utf-8")
    name = committed.relative_to(ROOT)
    assert committed.is_file(), f"{name} is missing: run python -m lightplace_ros.docs_gen"
    old = committed.read_text(encoding="utf-8")
    if old != text:
        diff = "".join(list(difflib.unified_diff(old.splitlines(True), text.splitlines(True),
                                                 str(name), str(regenerated)))[:40])
        pytest.fail(f"{name} is stale: run python -m lightplace_ros.docs_gen\n{diff}")


def test_commands_page_is_current(tmp_path):
    _check_current(tmp_path, commands.OUTPUT, commands.render())


def test_nodes_page_is_current(tmp_path):
    _check_current(tmp_path, nodes.OUTPUT, nodes.generate())


def test_commands_page_has_every_flag_of_every_subcommand():
    from lightplace_ros.cli import SUBCOMMANDS
    text = commands.OUTPUT.read_text(encoding="utf-8")
    for name in SUBCOMMANDS:
        section = text.split(f"## `lightplace {name}`\n", 1)[1].split("\n## ", 1)[0]
        _, parser = commands.command_parser(name)
        for action in parser._actions:
            if action.dest not in ("help", "debug", "verbose", "quiet"):
                shown = action.option_strings[0] if action.option_strings else action.dest
                assert f"| `{shown}" in section or f"| `[{shown}" in section, (name, shown)


def test_usage_line_is_one_line_in_argparse_order():
    _, parser = commands.command_parser("replay")
    assert commands.usage(parser) == (
        "lightplace replay [-h] [--rate RATE | --fast] [--topics TOPICS [TOPICS ...]] "
        "[--linger LINGER] [--rebuild-belief] [--allow-truncated] [--level LEVEL] "
        "[--env-seed ENV_SEED] [--seed SEED] [--model {factor-graph,gp}] [--debug] [-v | -q] "
        "[bag]")


def test_interface_section_renders_the_snapshot_schema():
    """A node's section shows every kind of interface of the snapshot, under the graph name."""
    interfaces = {"publishers": {"/plan": ["lightplace_msgs/msg/Plan"]},
                  "subscriptions": {"/step_report": ["lightplace_msgs/msg/StepReport"]},
                  "services": {"/planner/resume": ["std_srvs/srv/Trigger"]},
                  "clients": {"/x/get": ["std_srvs/srv/Trigger"]},
                  "action_servers": {"/go_to_cell": ["lightplace_msgs/action/GoToCell"]},
                  "action_clients": {"/apply_configuration":
                                     ["lightplace_msgs/action/ApplyConfiguration"]}}
    program = nodes.Program("lightplace_ros.nodes.planner_node",
                            [("sim", "planner", "always"), ("field", "planner", "with `--x`")])
    text = "\n".join(nodes._interfaces_text(program, {"sim": {"planner": interfaces}}))
    for kind, entries in interfaces.items():
        for name, types in entries.items():
            assert f"| {nodes.KIND_TITLES[kind]} | `{name}` | `{types[0]}` |" in text
    assert "field graph" in text and "not in the snapshot" in text


def test_every_snapshot_node_has_a_section():
    text = nodes.OUTPUT.read_text(encoding="utf-8")
    snapshot = json.loads((ROOT / "docs/reference/graph_interfaces.json").read_text())
    for graph in ("sim", "field"):
        for name in snapshot[graph]:
            assert f"(as `{name}`):" in text, (graph, name)
