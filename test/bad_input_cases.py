"""The cases of test_bad_input.py: bad command lines, files and environments (issue 29).

``{folder}`` in an argument or a variable is the folder ``write_inputs`` fills.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

USAGE, RUNTIME = 2, 1
SAMPLE_BAG = str(Path(__file__).resolve().parent.parent / "bags" / "level_a_12_steps.mcap")
BINARY = "binary.bin"
FIFO = "fifo"


@dataclass(frozen=True)
class Case:
    name: str
    argv: list[str]
    code: int
    names: str                       # what the error line must contain
    env: dict[str, str] = field(default_factory=dict)
    unset: tuple[str, ...] = ()
    status_lines: bool = False       # the command may print status lines before its error


_LEVEL = "n_obstacles: 2\nn_unknown_lights: 3\nn_target_lights: 2\nn_configured_lights: 2\n"
#: files the cases refer to as {folder}/<name>
FILES = {
    "level.yaml": _LEVEL,
    "graph.yaml": "nodes:\n  - {name: a, module: lightplace_ros.nodes.smoke_talker}\n",
    "plain.txt": "text\n",
}

#: every command that starts ROS, with arguments that would otherwise pass the checks
ROS_COMMAND_LINES = {
    "graph": ["graph", "--steps", "2", "--figure", ""],
    "launch": ["launch", "{folder}/graph.yaml"],
    "smoke": ["smoke"],
    "record": ["record", "-o", "{folder}/env.mcap"],
    "replay": ["replay", SAMPLE_BAG, "--fast"],
    "operator": ["operator"],
    "field": ["field", "--steps", "2"],
    "rehearse": ["rehearse", "--steps", "2"],
    "resume": ["resume", "--timeout", "1"],
}
#: a broken ROS environment -> what the line names
BAD_ENVIRONMENTS = {
    "domain-999": ({"ROS_DOMAIN_ID": "999"}, (), "999"),
    "domain-abc": ({"ROS_DOMAIN_ID": "abc"}, (), "'abc'"),
    "domain-negative": ({"ROS_DOMAIN_ID": "-1"}, (), "-1"),
    "rmw-bogus": ({"RMW_IMPLEMENTATION": "rmw_bogus"}, (), "rmw_bogus"),
    "discovery-wide": ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "WIDE"}, (), "'WIDE'"),
    "home-unset": ({}, ("HOME", "ROS_LOG_DIR", "ROS_HOME"), "HOME"),
}


def _environment_cases() -> list[Case]:
    return [Case(f"env-{command}-{label}", argv, USAGE, names, env=env, unset=unset)
            for command, argv in ROS_COMMAND_LINES.items()
            for label, (env, unset, names) in BAD_ENVIRONMENTS.items()]


CASES: list[Case] = [
    *_environment_cases(),
]


def write_inputs(folder: Path) -> Path:
    """The files the cases name, in ``folder``."""
    for name, text in FILES.items():
        (folder / name).write_text(text, encoding="utf-8")
    (folder / BINARY).write_bytes(bytes(range(256)) * 4)
    os.mkfifo(folder / FIFO)
    return folder
