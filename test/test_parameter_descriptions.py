"""Every parameter of every node has a description (``ros2 param describe`` says what it is for).

The nodes are every module of ``lightplace_ros.nodes`` that defines a Node subclass, and the
operator prompt. ``docs_gen.nodes.read_descriptors`` constructs them all in one child process
and reads the descriptors the nodes report (``Node.describe_parameters``), as the generated
node reference does.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

from lightplace_ros.docs_gen.node_descriptors import OPERATOR_MODULE
from lightplace_ros.docs_gen.nodes import read_descriptors

pytestmark = pytest.mark.timeout(120)
NODES_DIR = Path(__file__).resolve().parents[1] / "lightplace_ros" / "nodes"


def node_modules() -> list[str]:
    """The modules of ``lightplace_ros.nodes`` that define a class deriving from ``Node``."""
    found = []
    for path in sorted(NODES_DIR.glob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        classes = [c for c in tree.body if isinstance(c, ast.ClassDef)]
        if any(getattr(base, "id", None) == "Node" for c in classes for base in c.bases):
            found.append(f"lightplace_ros.nodes.{path.stem}")
    return found


def test_the_node_modules_are_found():
    modules = node_modules()
    assert {"lightplace_ros.nodes.planner_node", "lightplace_ros.nodes.smoke_talker",
            "lightplace_ros.nodes.kobuki_standin_node"} <= set(modules)
    assert "lightplace_ros.nodes.diagnostics" not in modules


def test_every_parameter_of_every_node_has_a_description():
    described = read_descriptors([OPERATOR_MODULE, *node_modules()])
    missing = [f"{module}: {p['name']}" for module, info in described.items()
               for p in info["parameters"] if not p["description"].strip()]
    assert not missing, "parameters without a description:\n" + "\n".join(missing)
    assert sum(len(info["parameters"]) for info in described.values()) > 250
