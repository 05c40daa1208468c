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


BIG = "2147483648"   # one more than the nodes' int32 range
#: integer flags of the mission commands -> the bad values each is tried with
INTEGER_FLAGS = {"--env-seed": ("-1", BIG, "1.5", "abc", ""), "--seed": ("-3", BIG, "1e3", "x"),
                 "--steps": ("0", "-1", BIG, "2.0", "many")}
MISSION_ONLY_INTEGER_FLAGS = {"--max-reconfigurations": ("-1", BIG, "x"),
                              "--min-steps-between-reconfigurations": ("-2", BIG, "0.5")}
CHOICE_FLAGS = {"--model": "kalman", "--trigger": "sometimes", "--placer": "random-walk",
                "--planner": "astar", "--system": "best", "--trigger-statistic": "median"}


def _flag_cases() -> list[Case]:
    cases = []
    for command in ("mission", "graph", "scenario"):
        flags = dict(INTEGER_FLAGS) if command != "scenario" else {
            k: v for k, v in INTEGER_FLAGS.items() if k != "--steps"}
        if command != "scenario":
            flags.update(MISSION_ONLY_INTEGER_FLAGS)
        for flag, values in flags.items():
            for i, value in enumerate(values):
                cases.append(Case(f"{command}{flag}-{i}", [command, flag, value], USAGE,
                                  f"{flag}: must be an integer in"))
    for command in ("mission", "graph"):
        cases += [Case(f"{command}{flag}", [command, flag, value], USAGE, repr(value))
                  for flag, value in CHOICE_FLAGS.items()]
        cases += [
            Case(f"{command}-regime", [command, "--regime", "bright"], USAGE, "'bright'"),
            Case(f"{command}-trigger-param-nan", [command, "--trigger-param", "nan"], USAGE, "'nan'"),
            Case(f"{command}-trigger-param-inf", [command, "--trigger-param", "inf"], USAGE, "'inf'"),
            Case(f"{command}-trigger-param-text", [command, "--trigger-param", "x"], USAGE, "'x'"),
            Case(f"{command}-logprob-below-one", [command, "--trigger-param", "0.9"], USAGE, "0.9"),
            Case(f"{command}-every-zero", [command, "--trigger", "every", "--trigger-param", "0"],
                 USAGE, "got 0"),
            Case(f"{command}-every-fraction", [command, "--trigger", "every", "--trigger-param",
                                               "2.5"], USAGE, "2.5"),
            Case(f"{command}-first-with-param", [command, "--trigger", "first", "--trigger-param",
                                                 "3"], USAGE, "--trigger-param 3"),
            Case(f"{command}-baseline-last-param", [command, "--system", "baseline", "--trigger",
                                                    "last", "--trigger-param", "3"], USAGE, "'last'"),
            Case(f"{command}-brightness-big", [command, "--fixed-brightness", "1.5"], USAGE, "1.5"),
            Case(f"{command}-brightness-negative", [command, "--fixed-brightness", "-0.1"], USAGE, "'-0.1'"),
            Case(f"{command}-brightness-nan", [command, "--fixed-brightness", "nan"], USAGE, "'nan'"),
            Case(f"{command}-level-unknown", [command, "--level", "Z"], USAGE, "'Z'"),
            Case(f"{command}-flag-unknown", [command, "--speed", "3"], USAGE, "--speed"),
            Case(f"{command}-steps-missing-value", [command, "--steps"], USAGE, "--steps"),
        ]
    return cases


CASES: list[Case] = [
    *_environment_cases(),
    *_flag_cases(),
]


def write_inputs(folder: Path) -> Path:
    """The files the cases name, in ``folder``."""
    for name, text in FILES.items():
        (folder / name).write_text(text, encoding="utf-8")
    (folder / BINARY).write_bytes(bytes(range(256)) * 4)
    os.mkfifo(folder / FIFO)
    return folder
