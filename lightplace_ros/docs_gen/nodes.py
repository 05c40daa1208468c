"""``docs/reference/nodes.md``: every node of the sim and field graphs, from the nodes themselves.

Which nodes there are, under which names, comes from the graph descriptions
(``graph.sim_graph_specs``, ``field_graph.field_nodes``, with every option that adds a node);
what each does is its module docstring's first paragraph. The parameters are the ones each
node really declares: ``node_descriptors`` constructs every node in a child process (one rclpy
context on an isolated domain) and reads their defaults and ``ParameterDescriptor``s (type,
description, range, read-only) from the nodes. The topics, services and actions are those of
the running graphs, from ``docs/reference/graph_interfaces.json`` (``graph_interfaces``).
"""
from __future__ import annotations

import importlib
import json
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

from lightplace_ros.docs_gen import graph_interfaces
from lightplace_ros.docs_gen.markdown import (REFERENCE, ROOT, code, first_paragraph,
                                              generated_line, page_main, table)
from lightplace_ros.docs_gen.node_descriptors import OPERATOR_MODULE

OUTPUT = REFERENCE / "nodes.md"
COMMAND = "python -m lightplace_ros.docs_gen.nodes"
GRAPH_TITLES = {"sim": "sim graph (`lightplace graph`)",
                "field": "field graph (`lightplace field`, `lightplace rehearse`, `field.launch.py`)"}
KIND_TITLES = {"publishers": "publishes", "subscriptions": "subscribes",
               "services": "service server", "clients": "service client",
               "action_servers": "action server", "action_clients": "action client"}


REHEARSAL = "in a rehearsal only"
WEB_OPERATOR = "with `--operator web` (`lightplace operator --web`)"
#: the configurations the interface snapshot runs (``graph_interfaces.sim_specs``: the sim
#: graph's default nodes; ``field_specs``: a rehearsal whose operator is the real page)
SNAPSHOT_RUNS = {("sim", "always"), ("field", "always"), ("field", REHEARSAL),
                 ("field", WEB_OPERATOR)}
#: snapshot node names two programs share, and the program the snapshot ran under that name
SNAPSHOT_PROGRAMS = {("field", "operator"): OPERATOR_MODULE}


@dataclass
class Program:
    """One node program (a module) and where the graphs run it: (graph, name, when) triples."""
    module: str
    runs: list[tuple[str, str, str]] = field(default_factory=list)
    script: str = ""

    def names(self, graph: str | None = None, snapshot: bool = False) -> list[str]:
        """The names it runs under (in ``graph``; only in the snapshot's configurations)."""
        return sorted({name for g, name, when in self.runs if graph in (None, g)
                       and (not snapshot or self._in_snapshot(g, name, when))})

    def _in_snapshot(self, graph: str, name: str, when: str) -> bool:
        return ((graph, when) in SNAPSHOT_RUNS
                and SNAPSHOT_PROGRAMS.get((graph, name), self.module) == self.module)


def programs() -> list[Program]:
    """Every node program of the sim and field graphs, in start order, with the names and
    conditions the graph descriptions give them."""
    from lightplace_ros import field_graph as fg
    from lightplace_ros.core.settings import MissionSettings
    from lightplace_ros.graph import sim_graph_specs
    found: dict[str, Program] = {}

    def add(graph: str, nodes, when: str) -> None:
        for name, module, script in nodes:
            module = OPERATOR_MODULE if module == "lightplace_ros.cli" else module
            program = found.setdefault(module, Program(module))
            program.script = program.script or script
            if not any(run[:2] == (graph, name) for run in program.runs):
                program.runs.append((graph, name, when))

    sim = lambda **extra: [(s.name, s.module, "") for s in sim_graph_specs(   # noqa: E731
        MissionSettings(), Path("result.json"), **extra)]
    add("sim", sim(), "always")
    add("sim", sim(record="run.mcap"), "with `--record`")
    add("sim", sim(foxglove=8765), "with `--foxglove`")
    field_run = lambda **options: [(n.name, n.module, n.executable)   # noqa: E731
                                   for n in fg.field_nodes(fg.FieldOptions(**options))]
    add("field", field_run(), "always")
    add("field", field_run(rehearsal=True, operator="scripted"), REHEARSAL)
    add("field", field_run(operator="web"), WEB_OPERATOR)
    add("field", field_run(foxglove_port=8765), "with `--foxglove`")
    operator = found.setdefault(OPERATOR_MODULE, Program(OPERATOR_MODULE))
    operator.script = "lightplace operator"   # the field graph starts it as ``lightplace operator --web``
    operator.runs.insert(0, ("", "operator", "started by hand: `lightplace operator` in a "
                                             "terminal, for any graph"))
    return list(found.values())


def read_descriptors(modules: list[str]) -> dict:
    """``node_descriptors``'s JSON for ``modules`` (constructs the nodes in a child process)."""
    done = subprocess.run([sys.executable, "-m", "lightplace_ros.docs_gen.node_descriptors",
                           *modules], capture_output=True, text=True, cwd=ROOT, timeout=120)
    if done.returncode != 0:
        raise RuntimeError(f"reading the nodes' parameters failed (exit {done.returncode}):\n"
                           f"{done.stderr[-3000:]}")
    return json.loads(done.stdout)


def _number(value: float) -> str:
    return f"{value:.12g}"


def _limits(p: dict) -> str:
    text = [f"{_number(low)} .. {_number(high)}" + (f" step {_number(step)}" if step else "")
            for low, high, step in filter(None, [p["floating_point_range"]])]
    text += [f"{low} .. {high}" + (f" step {step}" if step > 1 else "")
             for low, high, step in filter(None, [p["integer_range"]])]
    text += [p["constraints"]] if p["constraints"] else []
    text += ["read-only"] if p["read_only"] else []
    text += ["any type"] if p["dynamic_typing"] else []
    return "; ".join(text)


def _default(p: dict) -> str:
    return code(json.dumps(p["default"])) if p["has_default"] else "none (declared with a type only)"


def parameter_table(parameters: list[dict]) -> str:
    return table(["parameter", "type", "default", "description", "range, read-only"],
                 [[code(p["name"]), p["type"], _default(p), p["description"] or "-", _limits(p)]
                  for p in parameters])


def mission_parameters(described: dict) -> list[dict]:
    """The parameters every node that declares ``level`` declares identically."""
    sets = [v["parameters"] for v in described.values()
            if any(p["name"] == "level" for p in v["parameters"])]
    if not sets:
        return []
    keys = [{json.dumps(p, sort_keys=True) for p in parameters} for parameters in sets]
    return [p for p in sets[0] if all(json.dumps(p, sort_keys=True) in k for k in keys)]


def interface_table(interfaces: dict) -> str:
    rows = [[KIND_TITLES[kind], code(name), ", ".join(code(t) for t in types)]
            for kind in KIND_TITLES for name, types in sorted(interfaces.get(kind, {}).items())]
    return table(["", "name", "type"], rows) if rows else "None."


def _runs_text(program: Program, robot: dict[str, bool]) -> str:
    lines = []
    for graph, name, when in program.runs:
        where = f"in the {GRAPH_TITLES[graph]}, {when}" if graph else when
        host = ("" if graph != "field" or name not in robot else
                "; on the robot laptop" if robot[name] else "; on the workstation")
        lines.append(f"- as {code(name)}: {where}{host}")
    return "\n".join(lines)


def _interfaces_text(program: Program, snapshot: dict) -> list[str]:
    parts = []
    for graph in ("sim", "field"):
        if not program.names(graph):
            continue
        captured = [name for name in program.names(graph, snapshot=True)
                    if snapshot.get(graph, {}).get(name) is not None]
        if not captured:
            parts.append(f"Topics, services and actions in the {GRAPH_TITLES[graph]}: not in "
                         f"the snapshot (the snapshot's graph runs without this node).")
        for name in captured:
            parts += [f"Topics, services and actions in the {GRAPH_TITLES[graph]} (as {code(name)}):",
                      interface_table(snapshot[graph][name])]
    return parts


def node_section(program: Program, described: dict, mission: list[dict], snapshot: dict,
                 robot: dict[str, bool]) -> str:
    module = importlib.import_module(program.module)
    info = described[program.module]
    own = [p for p in info["parameters"] if p not in mission]
    started = f"`python -m {program.module}`" + (f" or `{program.script}`" if program.script else "")
    parts = [f"## {' / '.join(program.names())}: `{program.module}`",
             first_paragraph(module.__doc__),
             f"Started as {started} (default node name {code(info['node'])}). It runs\n\n"
             f"{_runs_text(program, robot)}"]
    if len(own) < len(info["parameters"]):
        parts.append("Parameters: the [mission parameters](#mission-parameters), and:")
    else:
        parts.append("Parameters:")
    parts.append(parameter_table(own) if own else "None.")
    return "\n\n".join(parts + _interfaces_text(program, snapshot))


def render(found: list[Program], described: dict, snapshot: dict) -> str:
    from lightplace_ros.field_graph import FIELD_GRAPH, STAND_INS
    robot = {node.name: node.robot for node in (*FIELD_GRAPH, *STAND_INS)}
    mission = mission_parameters(described)
    users = sorted({name for p in found for name in p.names()
                    if mission and all(m in described[p.module]["parameters"] for m in mission)})
    index = table(["node", "program", "graphs"],
                  [[", ".join(code(n) for n in p.names()), code(p.module),
                    ", ".join(sorted({g for g, _, _ in p.runs if g})) or "by hand"]
                   for p in found])
    parts = [
        generated_line(COMMAND, "the nodes' own parameter descriptors and "
                                "docs/reference/graph_interfaces.json"),
        "# Node reference",
        "For anyone configuring, wiring or debugging the graphs: every node of the sim graph "
        "and of the field graph, what it does, its parameters as the node itself declares "
        "them (type, default, description, range; set them with `-p name:=value` or a params "
        "file's `ros__parameters`; a read-only one is fixed once the node runs), and its "
        "topics, services and actions as the running graphs have them (names after the "
        "graphs' remapping; ROS's own, such as `/rosout` and the parameter services, left out). "
        "A description `-`: the node declares that parameter without one.",
        index,
        "## Mission parameters",
        "Every node that builds the mission's scenario declares these, the same in each "
        f"({', '.join(code(u) for u in users)}): they all build the same world from the same "
        "level and seeds, and a node given another grid stops at start, naming the parameter.",
        parameter_table(mission),
    ] + [node_section(p, described, mission, snapshot, robot) for p in found]
    return "\n\n".join(parts) + "\n"


def generate() -> str:
    found = programs()
    return render(found, read_descriptors([p.module for p in found]), graph_interfaces.load())


main = page_main(OUTPUT, generate)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
