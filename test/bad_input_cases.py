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
    "params_types.yaml": "light_sensor:\n  ros__parameters:\n    sensor_intensity_constant: abc\n",
    "params_line_format.yaml": "serial_lux:\n  ros__parameters:\n    line_format: '([0-9]+)(x)'\n",
    # values a node's rule refuses (core.node_rules), refused before the start
    "params_on_blocked.yaml": "planner:\n  ros__parameters:\n    on_blocked: sideways\n",
    "params_everyone.yaml": "/**:\n  ros__parameters:\n    baud: 1234\n",
    "params_int_double.yaml": "light_sensor:\n  ros__parameters:\n    pose_timeout: 1\n",
    "params_yaw_nan.yaml": "turtlebot_bridge:\n  ros__parameters:\n    grid_yaw: .nan\n",
    "params_section_list.yaml": "planner: [1, 2]\n",
    "params_misspelt_node.yaml": "planer:\n  ros__parameters:\n    on_blocked: avoid\n",
    "params_backoff.yaml": "turtlebot_bridge:\n  ros__parameters:\n    backoff_speed: 5.0\n",
    "readings_direct.csv": "distance_m,reading\n0.5,12000\n1.0,3070\n2.0,770\n",
    "params_set_by_run.yaml": "field_survey:\n  ros__parameters:\n    survey_budget: 30\n",
}
_BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [*{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, "
    f"*{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}]\n" for i in range(8))
#: level files -> what the error line names
LEVEL_FILES = {
    "grid_int": (_LEVEL + "grid: 13\n", "grid"),
    "grid_text": (_LEVEL + "grid: [13, x]\n", "'x'"),
    "grid_fraction": (_LEVEL + "grid: [13.5, 13]\n", "13.5"),
    "grid_one": (_LEVEL + "grid: [1, 13]\n", "grid"),
    "grid_three": (_LEVEL + "grid: [13, 13, 13]\n", "grid"),
    "grid_huge": (_LEVEL + "grid: [400, 400]\n", "400x400"),
    "grid_nan": (_LEVEL + "grid: [.nan, 13]\n", "grid"),
    "spacing_text": (_LEVEL + "spacing: abc\n", "'abc'"),
    "spacing_zero": (_LEVEL + "spacing: 0\n", "spacing"),
    "spacing_negative": (_LEVEL + "spacing: -0.35\n", "spacing"),
    "unknown_field": (_LEVEL + "colour: red\n", "colour"),
    "name_list": (_LEVEL + "name: [1, 2]\n", "name must be a text"),
    "missing_field": ("n_obstacles: 2\n", "n_target_lights"),
    "negative_count": (_LEVEL.replace("n_obstacles: 2", "n_obstacles: -2"), "-2"),
    "fraction_count": (_LEVEL.replace("n_obstacles: 2", "n_obstacles: 2.5"), "2.5"),
    "bool_count": (_LEVEL.replace("n_obstacles: 2", "n_obstacles: true"), "True"),
    "billion_obstacles": (_LEVEL.replace("n_obstacles: 2", "n_obstacles: 1000000000"), "1000000000"),
    "many_unknown": (_LEVEL.replace("n_unknown_lights: 3", "n_unknown_lights: 200000000"), "200000000"),
    "many_targets": (_LEVEL.replace("n_target_lights: 2", "n_target_lights: 170"), "170"),
    "many_configured": (_LEVEL.replace("n_configured_lights: 2", "n_configured_lights: 999"), "999"),
    "no_targets": (_LEVEL.replace("n_target_lights: 2", "n_target_lights: 0"), "target"),
    "brightness_big": (_LEVEL + "unknown_brightness: 2\n", "unknown_brightness"),
    "reflectivity_big": (_LEVEL + "reflectivity: 1.5\n", "reflectivity"),
    "clip_big": (_LEVEL + "clip_distance: 1.0\n", "clip_distance"),
    "objective": (_LEVEL + "placement_objective: l3\n", "'l3'"),
    "side_range": (_LEVEL + "obstacle_side_range: [0.7, 0.3]\n", "obstacle_side_range"),
    "side_range_big": (_LEVEL + "obstacle_side_range: [0.3, 9.0]\n", "do not fit"),
    "empty": ("", "empty"),
    "list": ("- 1\n- 2\n", "mapping"),
    "scalar": ("42\n", "mapping"),
    "broken": ("grid: [13, 13\n", "YAML"),
    "tab": ("n_obstacles:\t2\n\tx: 1\n", "YAML"),
    "duplicate_key": (_LEVEL + "n_obstacles: 5\n", "'n_obstacles' is given twice"),
    "alias_bomb": (_LEVEL + _BOMB, "aliases"),
    "alias_small": (_LEVEL + "x: &x 2\nn_extra: *x\n", "aliases"),
    "obstacle_outside": (_LEVEL + "obstacles:\n  - {box: [50, 1, 0.5, 0.5]}\n  - {box: [1, 1, 0.5, 0.5]}\n",
                         "entry 1"),
    "obstacle_shape": (_LEVEL + "obstacles:\n  - {triangle: [1, 1, 1]}\n  - {box: [1, 1, 0.5, 0.5]}\n",
                       "entry 1"),
    "obstacles_count": (_LEVEL + "obstacles:\n  - {box: [1, 1, 0.5, 0.5]}\n", "n_obstacles is 2"),
    "obstacles_not_list": (_LEVEL + "obstacles: 3\n", "obstacles must be a list"),
    "target_outside": (_LEVEL + "target_lights: [[1, 1], [99, 1]]\n", "entry 2"),
    "target_text": (_LEVEL + "target_lights: [[1, 1], [a, 1]]\n", "entry 2"),
    "unknown_brightness_entry": (_LEVEL + "unknown_lights: [[1, 1, 3], [2, 2], [3, 3]]\n", "brightness"),
    "light_in_obstacle": (_LEVEL + "obstacles:\n  - {box: [1, 1, 1, 1]}\n  - {box: [3, 3, 0.5, 0.5]}\n"
                          "target_lights: [[1, 1], [2.5, 2.5]]\n", "inside obstacles entry 1"),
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


_NODE = "nodes:\n  - {name: a, module: lightplace_ros.nodes.smoke_talker, "
#: graph files -> what the error line names
GRAPH_FILES = {
    "no_name": ("nodes:\n  - {module: lightplace_ros.nodes.smoke_talker}\n", "name"),
    "string_node": ("nodes:\n  - talker\n", "'talker'"),
    "unknown_key": (_NODE + "colour: red}\n", "colour"),
    "no_module": ("nodes:\n  - {name: a}\n", "'a'"),
    "both": (_NODE + "command: prog}\n", "exactly one"),
    "bad_name": ("nodes:\n  - {name: 'my node', module: m}\n", "'my node'"),
    "int_name": ("nodes:\n  - {name: 3, module: m}\n", "name"),
    "non_ascii_name": ("nodes:\n  - {name: n\u00f6de, module: m}\n", "ASCII"),
    "no_params_file": (_NODE + "params_file: nowhere.yaml}\n", "nowhere.yaml"),
    "params_file_folder": (_NODE + "params_file: a_folder.yaml}\n", "is a folder"),
    "params_file_fifo": (_NODE + "params_file: fifo}\n", "not a regular file"),
    "params_file_duplicate": (_NODE + "params_file: duplicate_params.yaml}\n", "given twice"),
    "parameters_int": (_NODE + "parameters: 3}\n", "parameters"),
    "parameters_mapping": (_NODE + "parameters: {rate: {a: 1}}}\n", "'rate'"),
    "parameters_null": (_NODE + "parameters: {rate: null}}\n", "'rate'"),
    "remaps_list": (_NODE + "remaps: [a, b]}\n", "remaps"),
    "remap_int": (_NODE + "remaps: {a: 3}}\n", "remaps 'a'"),
    "env_int": (_NODE + "env: {RATE: 10}}\n", "env 'RATE'"),
    "env_bool": (_NODE + "env: {DEBUG: true}}\n", "env 'DEBUG'"),
    "env_list": (_NODE + "env: [A]}\n", "env"),
    "on_exit": (_NODE + "on_exit: restart}\n", "'restart'"),
    "command_quote": ("nodes:\n  - {name: a, command: \"prog 'unbalanced\"}\n", "quotation"),
    "command_int_word": ("nodes:\n  - {name: a, command: [prog, 3]}\n", "command"),
    "module_int": ("nodes:\n  - {name: a, module: 3}\n", "module"),
    "empty_nodes": ("nodes: []\n", "nodes"),
    "nodes_missing": ("graph: {}\n", "nodes"),
    "nodes_string": ("nodes: abc\n", "'a'"),
    "broken": ("nodes: [\n", "YAML"),
    "twice": ("nodes:\n  - {name: a, module: m}\n  - {name: a, module: m}\n", "unique"),
    "duplicate_key": ("nodes:\n  - {name: a, module: m, name: b}\n", "'name' is given twice"),
    "alias_bomb": ("nodes: []\n" + _BOMB, "aliases"),
    "empty": ("", "nodes"),
    # a field node's value its rule refuses (core.node_rules), before any node starts
    "node_rule": ("nodes:\n  - {name: p, module: lightplace_ros.nodes.planner_node, "
                  "parameters: {on_blocked: sideways}}\n", "on_blocked must be 'pause'"),
}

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


def _file_cases() -> list[Case]:
    cases = []
    specials = {"fifo": (FIFO, "not a regular file"), "folder": ("a_folder.yaml", "is a folder"),
                "binary": (BINARY, "not a text file"), "missing": ("nowhere.yaml", "nowhere.yaml")}
    for command in ("mission", "graph", "scenario"):
        for label, (name, names) in {**{k: (f"level_{k}.yaml", v[1])
                                        for k, v in LEVEL_FILES.items()}, **specials}.items():
            cases.append(Case(f"{command}-level-{label}", [command, "--level", f"{{folder}}/{name}"],
                              USAGE, names))
    for label, (_, names) in {**{k: (None, v[1]) for k, v in GRAPH_FILES.items()},
                              **{k: v for k, v in specials.items()}}.items():
        name = f"graph_{label}.yaml" if label in GRAPH_FILES else specials[label][0]
        cases.append(Case(f"launch-{label}", ["launch", f"{{folder}}/{name}"], USAGE, names))
    return cases


#: damaged or foreign bags -> (commands, exit code, what the line names)
BAGS = {
    "corrupt_schema": (("bag-info",), RUNTIME, "definition of lightplace_msgs/msg/StepReport is damaged"),
    "garbage_payload": (("bag-info",), RUNTIME, "does not decode"),
    "no_schema": (("bag-info",), RUNTIME, "without a schema"),
    "bad_metadata": (("replay --rebuild-belief",), RUNTIME, "steps 'many' is not a number"),
    "negative_metadata": (("replay --rebuild-belief",), RUNTIME, "env_seed"),
    "empty_metadata": (("replay --rebuild-belief",), RUNTIME, "no mission settings"),
    "foreign_type": (("replay --fast",), USAGE, "'foo_msgs/msg/Bar', which is not installed"),
    "flipped_length": (("bag-info", "replay --rebuild-belief", "replay --fast"), RUNTIME, "is corrupt"),
    "flipped_text": (("bag-info", "replay --rebuild-belief", "replay --fast"), RUNTIME, "is corrupt"),
    "truncated": (("bag-info", "replay --rebuild-belief", "replay --fast"), RUNTIME, "truncated"),
    "magic_only": (("bag-info", "replay --rebuild-belief", "replay --fast"), RUNTIME, "truncated"),
    "empty": (("bag-info", "replay --rebuild-belief", "replay --fast"), RUNTIME, "empty.mcap"),
    "binary": (("bag-info", "replay --rebuild-belief", "replay --fast"), RUNTIME, "not an MCAP bag"),
    "a_folder": (("bag-info", "replay --rebuild-belief", "replay --fast"), RUNTIME, "is a folder"),
    "fifo": (("bag-info", "replay --rebuild-belief", "replay --fast"), RUNTIME, "not a regular file"),
    "nowhere": (("bag-info", "replay --rebuild-belief", "replay --fast"), RUNTIME, "nowhere.mcap"),
}


def _bag_cases() -> list[Case]:
    cases = []
    for label, (commands, code, names) in BAGS.items():
        name = {"binary": BINARY, "fifo": FIFO}.get(label, f"{label}.mcap")
        for command in commands:
            words = command.split()
            cases.append(Case(f"{'-'.join(words)}-{label}".replace("--", ""),
                              [*words, f"{{folder}}/{name}"], code, names))
    return cases


_EXP = ["experiment", "model", "--out"]
#: other commands' bad input: (name, argv, code, what the line names)
OTHER = [
    ("experiment-huge-panel", [*_EXP, "{folder}/exp_huge", "--envs", "100000", "--seeds", "100000",
                               "--report-only"], USAGE, "40000000000 missions"),
    ("experiment-report-empty", [*_EXP, "{folder}/exp_empty", "--report-only", "--quick"], USAGE,
     "no finished run"),
    ("experiment-report-corrupt", [*_EXP, "{folder}/exp_corrupt", "--report-only", "--quick"], USAGE,
     "no finished run"),
    ("experiment-report-half", [*_EXP, "{folder}/exp_half", "--report-only", "--quick"], USAGE,
     "no finished run"),
    ("experiment-all-report-binary", ["experiment", "all", "--out", "{folder}/exp_binary",
                                      "--report-only"], USAGE, "no finished run"),
    ("experiment-out-fifo", [*_EXP, "{folder}/fifo"], USAGE, "is a file, not a folder"),
    ("experiment-address-local", [*_EXP, "{folder}/exp_x", "--address", "h:1"], USAGE, "--engine ray"),
    ("experiment-envs-big", [*_EXP, "{folder}/exp_x", "--envs", BIG], USAGE, "--envs"),
    ("experiment-regime", [*_EXP, "{folder}/exp_x", "--regime", "bright"], USAGE, "'bright'"),
    ("field-study-time-scale", ["field-study", "--out", "{folder}/fs_x", "--time-scale", "25"], USAGE,
     "--time-scale"),
    ("field-study-report-empty", ["field-study", "--out", "{folder}/fs_empty", "--report-only"], USAGE,
     "no finished run"),
    ("field-study-address-local", ["field-study", "--out", "{folder}/fs_x", "--address", "h:1"], USAGE,
     "--engine ray"),
    ("field-study-seeds-zero", ["field-study", "--out", "{folder}/fs_x", "--seeds", "0"], USAGE, "--seeds"),
    ("field-study-out-fifo", ["field-study", "--out", "{folder}/fifo"], USAGE, "is a file, not a folder"),
    ("replay-topics-then-nothing", ["replay", "--topics", "/a"], USAGE, "bag"),
    ("replay-topics-only-bag", ["replay", "--topics", SAMPLE_BAG], USAGE, "--topics"),
    ("replay-topics-none-recorded", ["replay", "--topics", "/nothing", SAMPLE_BAG, "--fast"], RUNTIME,
     "/nothing"),
    ("replay-rebuild-with-topics", ["replay", "--rebuild-belief", "--topics", "/a", SAMPLE_BAG], USAGE,
     "--topics"),
    ("replay-rate-negative", ["replay", SAMPLE_BAG, "--rate", "-2"], USAGE, "--rate"),
    ("replay-rate-and-fast", ["replay", SAMPLE_BAG, "--rate", "2", "--fast"], USAGE, "--fast"),
    ("replay-linger-nan", ["replay", SAMPLE_BAG, "--linger", "nan"], USAGE, "--linger"),
    ("replay-seed-big", ["replay", SAMPLE_BAG, "--rebuild-belief", "--seed", BIG], USAGE, "--seed"),
    ("record-exists", ["record", "-o", "{folder}/existing.mcap"], USAGE, "--force"),
    ("record-folder", ["record", "-o", "{folder}/a_folder.mcap"], USAGE, "is a folder"),
    ("record-extension", ["record", "-o", "{folder}/run.bag"], USAGE, "run.bag"),
    ("record-flush-nan", ["record", "-o", "{folder}/r.mcap", "--flush-period", "nan"], USAGE, "'nan'"),
    ("graph-json-figure-extension", ["graph", "--json", "--figure", "{folder}/f.txt"], USAGE, "f.txt"),
    ("graph-record-exists-folder", ["graph", "--record", "{folder}/a_folder.mcap"], USAGE, "is a folder"),
    ("graph-run-dir-fifo", ["graph", "--run-dir", "{folder}/fifo"], USAGE, "is a file, not a folder"),
    ("graph-timeout-nan", ["graph", "--timeout", "nan"], USAGE, "'nan'"),
    ("graph-domain-id-text", ["graph", "--domain-id", "x"], USAGE, "'x'"),
    ("launch-timeout-negative", ["launch", "{folder}/graph.yaml", "--timeout", "-1"], USAGE, "'-1'"),
    ("launch-discovery", ["launch", "{folder}/graph.yaml", "--discovery", "WIDE"], USAGE, "'WIDE'"),
    ("smoke-timeout-inf", ["smoke", "--timeout", "inf"], USAGE, "'inf'"),
    ("smoke-domain-id", ["smoke", "--domain-id", "233"], USAGE, "'233'"),
    ("bench-only", ["bench", "--only", "gpu"], USAGE, "'gpu'"),
    ("bench-flag", ["bench", "--fast"], USAGE, "--fast"),
    ("bag-info-no-bag", ["bag-info"], USAGE, "bag"),
    ("calibrate-fifo", ["calibrate", "{folder}/fifo"], USAGE, "not a regular file"),
    ("calibrate-folder", ["calibrate", "{folder}/a_folder.yaml"], USAGE, "is a folder"),
    ("calibrate-params-fifo", ["calibrate", "{folder}/plain.txt", "--params", "{folder}/fifo"], USAGE,
     "not a regular file"),
    ("calibrate-level-folder", ["calibrate", "{folder}/plain.txt", "--level-file", "{folder}/a_folder.yaml"],
     USAGE, "is a folder"),
    ("operator-params-fifo", ["operator", "--params-file", "{folder}/fifo"], USAGE, "not a regular file"),
    ("operator-params-duplicate", ["operator", "--params-file", "{folder}/duplicate_params.yaml"], USAGE,
     "given twice"),
    ("field-params-folder", ["field", "--params-file", "{folder}/a_folder.yaml"], USAGE, "is a folder"),
    ("field-params-bomb", ["field", "--params-file", "{folder}/level_alias_bomb.yaml"], USAGE, "aliases"),
    ("rehearse-steps", ["rehearse", "--steps", "0"], USAGE, "--steps"),
    # flags a resumed run (or a rehearsal) would ignore: refused, naming them (issue 36)
    ("rehearse-resume-time-scale", ["rehearse", "--resume", "{folder}", "--time-scale", "2"], USAGE,
     "--time-scale cannot change a resumed run"),
    ("rehearse-resume-operator-noise", ["rehearse", "--resume", "{folder}", "--operator", "prompt",
                                        "--sensor-noise", "2"], USAGE, "--operator, --sensor-noise"),
    ("field-resume-operator", ["field", "--resume", "{folder}", "--operator", "web"], USAGE,
     "--operator cannot change"),
    ("field-resume-runs-dir", ["field", "--resume", "{folder}/a_folder.yaml", "--runs-dir", "/tmp"],
     USAGE, "--runs-dir cannot change"),
    ("rehearse-device", ["rehearse", "--device", "/dev/ttyACM0"], USAGE, "a rehearsal reads the simulated"),
    ("rehearse-web-port-big", ["rehearse", "--web-port", "70000"], USAGE, "a TCP port in 1..65535"),
    ("field-foxglove-port-text", ["field", "--foxglove", "abc"], USAGE, "a TCP port in 1..65535"),
    ("operator-port-big", ["operator", "--web", "--port", "99999"], USAGE, "a TCP port in 1..65535"),
    ("operator-param-unparsable", ["operator", "-p", "response_timeout:=[1,2"], USAGE,
     "response_timeout:=[1,2"),
    ("operator-param-refused", ["operator", "-p", "response_timeout:=-1.0"], USAGE,
     "parameter error: parameter 'response_timeout'"),
    ("resume-timeout-nan", ["resume", "--timeout", "nan"], USAGE, "'nan'"),
    ("scenario-output-folder", ["scenario", "-o", "{folder}/a_folder.mcap"], USAGE, "a_folder.mcap"),
    ("field-system", ["field", "--system", "best"], USAGE, "'best'"),
    ("rehearse-level-unknown", ["rehearse", "--level", "nowhere"], USAGE, "'nowhere'"),
    ("field-report-no-result", ["field-report", "{folder}", "--out", "{folder}/report"], USAGE,
     "no field_result.json"),
    ("field-report-no-folder", ["field-report", "{folder}/nowhere", "--out", "{folder}/report"],
     USAGE, "no such run folder"),
    ("field-report-no-out", ["field-report", "{folder}"], USAGE, "--out"),
    ("config-no-action", ["config"], USAGE, "action"),
    ("config-action", ["config", "show"], USAGE, "'show'"),
    ("config-dir-file", ["config", "init", "--config-dir", "{folder}/plain.txt"], USAGE,
     "is a file, not a folder"),
    ("operator-domain-id", ["operator", "--domain-id", "233"], USAGE, "'233'"),
    ("field-foxglove-bind-remote", ["field", "--foxglove", "--foxglove-bind", "0.0.0.0"], USAGE,
     "--foxglove-allow-remote"),
    ("rehearse-foxglove-bind-alone", ["rehearse", "--foxglove-bind", "0.0.0.0"], USAGE,
     "add --foxglove"),
    # issue 36: fail before the start (config folder, device, ports, settings' types)
    ("field-config-dir-missing", ["field", "--config-dir", "{folder}/no_such_config"], USAGE,
     "no such folder"),
    ("rehearse-config-dir-file", ["rehearse", "--config-dir", "{folder}/plain.txt"], USAGE,
     "not a folder"),
    ("field-device-folder", ["field", "--device", "{folder}/a_folder.yaml"], USAGE, "is a folder"),
    ("field-device-fifo", ["field", "--device", "{folder}/fifo"], USAGE, "not a character device"),
    ("field-device-missing", ["field", "--device", "{folder}/no_device"], USAGE, "no such device"),
    ("rehearse-foxglove-port", ["rehearse", "--foxglove", "70000"], USAGE, "1..65535"),
    ("rehearse-web-bind-foreign", ["rehearse", "--operator", "web", "--web-bind", "192.0.2.1"],
     USAGE, "cannot listen on 192.0.2.1"),
    ("rehearse-params-types", ["rehearse", "--params-file", "{folder}/params_types.yaml"], USAGE,
     "sensor_intensity_constant must be a number"),
    ("rehearse-params-line-format", ["rehearse", "--params-file",
                                     "{folder}/params_line_format.yaml"], USAGE, "line_format"),
    # a node parameter its node's rule refuses, refused before the start (core.node_rules)
    ("rehearse-params-on-blocked", ["rehearse", "--params-file", "{folder}/params_on_blocked.yaml"],
     USAGE, "planner.on_blocked must be 'pause'"),
    ("field-params-everyone-baud", ["field", "--params-file", "{folder}/params_everyone.yaml",
                                    "--device", "/dev/null"], USAGE, "(for node serial_lux) must be one of"),
    ("rehearse-params-misspelt-node", ["rehearse", "--params-file",
                                       "{folder}/params_misspelt_node.yaml"], USAGE,
     "section 'planer' names no node of the field graph"),
    ("rehearse-params-bridge-range", ["rehearse", "--params-file", "{folder}/params_backoff.yaml"],
     USAGE, "backoff_speed must be a number >= 0.001 and <= 0.7"),
    ("rehearse-params-int-for-double", ["rehearse", "--params-file",
                                        "{folder}/params_int_double.yaml"], USAGE, "decimal point (1.0"),
    ("rehearse-params-nan", ["rehearse", "--params-file", "{folder}/params_yaw_nan.yaml"], USAGE,
     "grid_yaw must be a number (finite"),
    ("field-params-section-list", ["field", "--params-file", "{folder}/params_section_list.yaml"],
     USAGE, "section 'planner' must be a mapping"),
    ("rehearse-params-set-by-the-run", ["rehearse", "--params-file",
                                        "{folder}/params_set_by_run.yaml"], USAGE,
     "survey_budget is set by --survey-budget"),
    # calibrate: a level file it would not write (no reflected readings), a config folder
    # that is a file (was exit 1 from mkdir)
    ("calibrate-level-file-no-reflection", ["calibrate", "{folder}/readings_direct.csv",
                                            "--level-file", "{folder}/level.yaml", "--params",
                                            "{folder}/params_types.yaml"], USAGE,
     "no reflectivity is fitted"),
    ("calibrate-config-dir-file", ["calibrate", "{folder}/readings_direct.csv", "--config-dir",
                                   "{folder}/plain.txt"], USAGE, "is a file, not a folder"),
    # a time scale the stand-ins refuse at their start (their rule is the flag's)
    ("rehearse-time-scale-tiny", ["rehearse", "--time-scale", "0.0001"], USAGE, "0.001..20"),
    ("rehearse-web-port-without-web", ["rehearse", "--web-port", "9000"], USAGE,
     "--web-port serves the operator page, which runs only with --operator web"),
    # a blank value is no value (read as a path it is the current folder)
    ("graph-run-dir-blank", ["graph", "--run-dir", ""], USAGE, "--run-dir: must not be empty"),
    ("bag-info-blank", ["bag-info", " "], USAGE, "bag: must not be empty"),
    ("field-params-file-blank", ["field", "--params-file", ""], USAGE, "must not be empty"),
    ("experiment-address-blank", [*_EXP, "{folder}/exp_x", "--address", ""], USAGE,
     "--address: must not be empty"),
    # a topic name that can match no topic (a file name, a dot, a digit first)
    ("record-topic-file-name", ["record", "-o", "{folder}/t.mcap", "run.mcap"], USAGE,
     "'run.mcap': not a ROS topic name"),
    ("replay-topics-digit", ["replay", "--topics", "/1a", SAMPLE_BAG], USAGE, "not a ROS topic name"),
    # the runs folder is checked, not made, before the other checks (it was made as ./~)
    ("rehearse-runs-dir-file", ["rehearse", "--runs-dir", "{folder}/plain.txt/runs"], USAGE,
     "is a file, not a folder"),
]

CASES: list[Case] = [
    *[Case(name, argv, code, names) for name, argv, code, names in OTHER],
    # the recorder node refuses it (after the status line): the command's own prefix, no bag
    Case("record-param-refused", ["record", "-o", "{folder}/refused.mcap", "--ros-args", "-p",
                                  "flush_period:=abc"], USAGE, "lightplace record: parameter error: flush_period",
         status_lines=True),
    # the recorder accepted a negative period (no rule); its rule is the flag's
    Case("record-param-negative", ["record", "-o", "{folder}/negative.mcap", "--ros-args", "-p",
                                   "flush_period:=-1.0"], USAGE,
         "lightplace record: parameter error: flush_period must be a number > 0", status_lines=True),
    Case("rehearse-config-env-missing", ["rehearse"], USAGE, "no such folder",
         env={"LIGHTPLACE_CONFIG_DIR": "{folder}/no_such_config"}),
    *_environment_cases(),
    *_flag_cases(),
    *_file_cases(),
    *_bag_cases(),
]


def _write_bag(path: Path, schema_name: str, schema_text: str, payload: bytes,
               metadata: dict[str, str] | None = None, topic: str = "/step_report",
               with_schema: bool = True) -> None:
    """A one-message MCAP bag, damaged as the arguments say."""
    from mcap.writer import Writer
    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2", library="test")
        schema_id = writer.register_schema(schema_name, "ros2msg", schema_text.encode()) \
            if with_schema else 0
        channel = writer.register_channel(topic, "cdr", schema_id)
        writer.add_message(channel, log_time=1, data=payload, publish_time=1)
        if metadata is not None:
            writer.add_metadata("lightplace_mission", metadata)
        writer.finish()


def _flipped_summary(byte: int) -> bytes:
    """The sample bag with one byte of its summary section (after the data) flipped."""
    import struct
    data = bytearray(Path(SAMPLE_BAG).read_bytes())
    summary_start = struct.unpack("<Q", data[-8 - 20:-8 - 12])[0]
    data[summary_start + byte] ^= 0xFF
    return bytes(data)


def _write_bags(folder: Path) -> None:
    from lightplace_ros.bag.schema import schema_text
    report = "lightplace_msgs/msg/StepReport"
    _write_bag(folder / "corrupt_schema.mcap", report, "int32 step\n%%% not a field ###\n[[", b"\0" * 8)
    _write_bag(folder / "garbage_payload.mcap", report, schema_text(report), b"\x07garbage")
    _write_bag(folder / "no_schema.mcap", report, "", b"\0" * 16, with_schema=False)
    _write_bag(folder / "foreign_type.mcap", "foo_msgs/msg/Bar", "int32 x\n", b"\0\1\0\0\7\0\0\0",
               topic="/bar")
    for name, metadata in (("bad_metadata", {"level": "A", "steps": "many"}),
                           ("negative_metadata", {"level": "A", "env_seed": "-4"}),
                           ("empty_metadata", {})):
        _write_bag(folder / f"{name}.mcap", report, schema_text(report), b"", metadata,
                   topic="/light_configuration")
    (folder / "flipped_length.mcap").write_bytes(_flipped_summary(1))
    (folder / "flipped_text.mcap").write_bytes(_flipped_summary(20))
    (folder / "truncated.mcap").write_bytes(Path(SAMPLE_BAG).read_bytes()[:100_000])
    (folder / "magic_only.mcap").write_bytes(b"\x89MCAP0\r\n")
    (folder / "empty.mcap").write_bytes(b"")


def write_inputs(folder: Path) -> Path:
    """The files the cases name, in ``folder``."""
    for name, text in FILES.items():
        (folder / name).write_text(text, encoding="utf-8")
    (folder / BINARY).write_bytes(bytes(range(256)) * 4)
    os.mkfifo(folder / FIFO)
    for name, (text, _) in LEVEL_FILES.items():
        (folder / f"level_{name}.yaml").write_text(text, encoding="utf-8")
    for name, (text, _) in GRAPH_FILES.items():
        (folder / f"graph_{name}.yaml").write_text(text, encoding="utf-8")
    (folder / "duplicate_params.yaml").write_text("a:\n  ros__parameters: {x: 1, x: 2}\n")
    (folder / "a_folder.yaml").mkdir()
    (folder / "existing.mcap").write_bytes(b"")
    for name, text in (("exp_corrupt", "garbage,\x00\n1,2,3\n"), ("exp_half", "key,level\nabc,A")):
        (folder / name).mkdir()
        (folder / name / "runs.csv").write_text(text)
    (folder / "a_folder.mcap").mkdir()
    (folder / "exp_binary").mkdir()
    (folder / "exp_binary" / "runs.csv").write_bytes(bytes(range(128, 256)) * 8 + b"\n")
    _write_bags(folder)
    return folder
