"""What ``lightplace field`` and ``lightplace rehearse`` check before the graph starts (issue
36, "fail before the start"): a value the nodes would refuse after the start (exit 1, a dead
run folder) or wait on forever is one line and exit 2 here, before a run folder is made.

- the params file has ROS's shape (node: ros__parameters: {name: value}), and each section
  names a node of the field graph (``planer:`` would be read by no node);
- no value in it is one the run sets itself (``field_survey: survey_budget`` is
  ``--survey-budget``'s: it would be ignored);
- its values have the types of the package's ``params/field.yaml`` as ROS types them
  (``sensor_intensity_constant: abc``, ``steps: "three"``, ``buffer_timeout: 5`` for a
  double), and pass the rules the nodes declare their parameters with
  (``core.node_rules``: ``planner: on_blocked: sideways``, ``serial_lux: baud: 1234``);
- ``serial_lux.line_format`` compiles with one capturing group;
- the level loads;
- a real run's sensor device exists and is a character device (not a folder, a FIFO, a file);
- the operator page's and the live view's address and port can be listened on, the ports in
  1..65535 (0: any free port).

``lightplace launch`` checks a graph file's field nodes with the same node rules
(``check_graph_values``).
"""
from __future__ import annotations

import re
import socket
import sys
from pathlib import Path

from lightplace_ros.cli.boundary import UsageError

#: the serial device a real run reads when neither ``--device`` nor the params file names one
DEFAULT_DEVICE = "/dev/ttyACM0"


def _setting(parameters: dict, node: str, name: str, default=None):
    for section in (node, "/**"):
        body = parameters.get(section) if isinstance(parameters, dict) else None
        values = body.get("ros__parameters") if isinstance(body, dict) else None
        if isinstance(values, dict) and name in values:
            return values[name]
    return default


def _kind(value) -> type | None:
    return next((kind for kind in (bool, int, float, str) if isinstance(value, kind)), None)


def check_value_types(parameters: dict, path: Path) -> None:
    """Each value of ``parameters`` that the package's ``params/field.yaml`` also sets must
    have its kind there, as ROS types it (``core.node_rules.Rule``: a whole number where it
    has one; a finite number with a decimal point for a double, which a node refuses as a
    whole number)."""
    from lightplace_ros.core.node_rules import Rule
    from lightplace_ros.core.params import params_file, read_yaml
    try:
        reference = read_yaml(params_file("field.yaml"))
    except (OSError, ValueError):
        return
    missing = object()
    if not isinstance(parameters, dict) or not isinstance(reference, dict):
        return
    for section, body in parameters.items():
        values = body.get("ros__parameters") if isinstance(body, dict) else None
        if not isinstance(values, dict):
            continue
        for name, value in values.items():
            model = _setting(reference, str(section), name, missing)
            want = None if model is missing else _kind(model)
            problem = Rule(want).problem(value) if want is not None else None
            if problem:
                raise UsageError(f"params file {path}: {section}.{name} {problem} (the "
                                 f"package's params/field.yaml has {model!r})")


def check_node_values(parameters: dict, path: Path) -> None:
    """Each value a node's rule (``core.node_rules.RULES``, what the node declares its
    parameter with) refuses is refused here, before the start: ``planner: on_blocked:
    sideways``, ``serial_lux: baud: 1234``; a ``/**`` value against every node's rule."""
    from lightplace_ros.core.node_rules import value_problems
    for section, body in parameters.items():
        values = body.get("ros__parameters") if isinstance(body, dict) else None
        for node, name, problem in value_problems(str(section), values or {}):
            where = f"{section}.{name}" + (f" (for node {node})" if section == "/**" else "")
            raise UsageError(f"params file {path}: {where} {problem}; the node would refuse "
                             f"it at its start")


def check_graph_values(specs) -> None:
    """The node rules (``core.node_rules``) for a graph file's nodes (``lightplace launch``):
    a node running a field node's module is checked, before the start, with that node's
    rules on its ``parameters`` and on its params file's ``/**`` and own sections."""
    from lightplace_ros.core.node_rules import value_problems
    from lightplace_ros.core.params import read_yaml
    from lightplace_ros.field_graph import FIELD_GRAPH, SCRIPTED_OPERATOR, STAND_INS
    ruled_as = {n.module: n.name for n in (*FIELD_GRAPH, *STAND_INS, SCRIPTED_OPERATOR)}
    for spec in specs:
        node = ruled_as.get(getattr(spec, "module", None) or "")
        if node is None:
            continue
        given = [("parameters", dict(spec.parameters or {}))]
        if spec.params_file:
            try:
                data = read_yaml(spec.params_file)
            except ValueError:
                data = None          # the launcher says what is wrong with it
            for section in ("/**", spec.name):
                body = data.get(section) if isinstance(data, dict) else None
                values = body.get("ros__parameters") if isinstance(body, dict) else None
                if isinstance(values, dict):
                    given.append((f"{spec.params_file} {section}", values))
        for where, values in given:
            for _, name, problem in value_problems(node, values):
                raise UsageError(f"node {spec.name!r} ({where}): {name} {problem}; the node "
                                 f"would refuse it at its start")


#: what a field run gives a node itself, whatever its params file says (``field_graph
#: .node_parameters``): node -> parameter -> what sets it; a checkpointed node's
#: ``checkpoint_file`` and ``run_id`` too (the run folder's). A params file that sets one would
#: be ignored without a word, so it is refused.
SET_BY_THE_RUN = {
    "field_survey": {"result_file": "the run folder", "survey": "--no-survey",
                     "survey_budget": "--survey-budget", "survey_stride": "--survey-stride",
                     "simulated_truth": "the command (field or rehearse)"},
    "recorder": {"output": "the run folder (bag_N.mcap)", "mission_metadata": "the run"},
}


def set_by_the_run(node: str) -> dict[str, str]:
    """``SET_BY_THE_RUN``'s entries of ``node``, with the checkpoint parameters of a
    checkpointed one."""
    from lightplace_ros.field_graph import FIELD_GRAPH, STAND_INS
    checkpointed = {n.name for n in (*FIELD_GRAPH, *STAND_INS) if n.checkpointed}
    own = {"checkpoint_file": "the run folder", "run_id": "the run folder"} \
        if node in checkpointed else {}
    return {**SET_BY_THE_RUN.get(node, {}), **own}


def field_node_names() -> set[str]:
    """Every node name a field run can have (``field_graph.field_nodes`` of a rehearsal with
    the scripted operator and the live view, and of a real run)."""
    from lightplace_ros.field_graph import FieldOptions, field_nodes
    return {node.name for options in (FieldOptions(), FieldOptions(
        rehearsal=True, operator="scripted", foxglove_port=0)) for node in field_nodes(options)}


def check_sections_name_nodes(parameters: dict, path: Path) -> None:
    """UsageError for a section that names no node of the field graph (``planer:``): no node
    reads it, so its values would be ignored without a word (a node warns only about the
    names it does not have in its own section)."""
    names = field_node_names()
    for section in parameters:
        name = str(section).strip("/")
        if name == "**" or "*" in name or name in names:
            continue
        raise UsageError(f"params file {path}: section {section!r} names no node of the field "
                         f"graph, so no node would read it (a misspelt node name?); its nodes "
                         f"are /** (every node), {', '.join(sorted(names))}")


def check_values_the_run_sets(parameters: dict, path: Path) -> None:
    """UsageError for a params-file value the run would replace by its own (``field_survey:
    survey_budget: 30`` is ``--survey-budget``'s to set)."""
    from lightplace_ros.field_graph import FIELD_GRAPH, STAND_INS
    nodes = [n.name for n in (*FIELD_GRAPH, *STAND_INS)]
    for section, body in parameters.items():
        values = body.get("ros__parameters") if isinstance(body, dict) else None
        targets = nodes if str(section).strip("/") == "**" else [str(section).strip("/")]
        for node in targets:
            for name in values or {}:
                setter = set_by_the_run(node).get(name)
                if setter:
                    raise UsageError(f"params file {path}: {section}.{name} is set by {setter} "
                                     f"for node {node}, so this value would be ignored; remove "
                                     f"it from the params file")


def check_line_format(parameters: dict, path: Path) -> None:
    from lightplace_ros.core.field.serial_lines import DEFAULT_LINE_FORMAT, compile_line_format
    text = _setting(parameters, "serial_lux", "line_format", DEFAULT_LINE_FORMAT)
    if not isinstance(text, str):
        raise UsageError(f"params file {path}: serial_lux.line_format must be a string, got "
                         f"{text!r}")
    try:
        compile_line_format(text)
    except ValueError as exc:
        raise UsageError(f"params file {path}: serial_lux.line_format {exc}, got "
                         f"{text!r}") from None


def check_level(parameters: dict) -> None:
    """The level every node builds loads (ScenarioError: exit 2 at the boundary)."""
    from lightplace_ros.core.light.scenario import load_level
    level = _setting(parameters, "belief", "level")
    if level is not None:
        load_level(str(level))


def device_problem(device: str) -> str | None:
    """Why ``device`` cannot be a serial sensor, or None."""
    from lightplace_ros.core.params import path_kind_problem
    return path_kind_problem(device, "device")


def check_device(device: str, flag: bool) -> None:
    problem = device_problem(device)
    if problem:
        where = "--device" if flag else "serial_lux.device"
        raise UsageError(f"{where} {device}: {problem}")


def check_port(flag: str, port) -> None:
    if not isinstance(port, int) or isinstance(port, bool) or not 0 <= port <= 65535:
        raise UsageError(f"{flag} {port}: a TCP port is 1..65535 (0: any free port)")


def check_listen(flag: str, host: str, port: int) -> None:
    """UsageError unless ``host``:``port`` can be listened on now (the port is then freed)."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise UsageError(f"{flag} {host!r}: not an address of this machine "
                         f"({getattr(exc, 'strerror', None) or exc})") from None
    family, kind, proto, _, address = infos[0]
    with socket.socket(family, kind, proto) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(address)
        except OSError as exc:
            raise UsageError(f"{flag}: cannot listen on {host}:{port} "
                             f"({exc.strerror or exc})") from None


def check_before_start(path: Path, options, part: str, device_flag: bool = False) -> None:
    """Every check above for a run of ``options`` on the params file at ``path``, for the
    nodes of ``part`` (``device_flag``: the device came from ``--device``)."""
    from lightplace_ros.core.params import read_yaml
    from lightplace_ros.field_graph import FieldRunError, check_parameter_sections
    try:
        parameters = read_yaml(path)
        check_parameter_sections(parameters, path)
    except (ValueError, FieldRunError) as exc:
        raise UsageError(str(exc) if isinstance(exc, FieldRunError) else f"params file {exc}") \
            from None
    check_sections_name_nodes(parameters, path)
    check_value_types(parameters, path)
    check_node_values(parameters, path)
    check_values_the_run_sets(parameters, path)
    check_level(parameters)
    robot, workstation = part in ("all", "robot"), part in ("all", "workstation")
    if robot:
        check_line_format(parameters, path)
    if robot and not options.rehearsal:
        device = options.device or _setting(parameters, "serial_lux", "device", DEFAULT_DEVICE)
        check_device(str(device), bool(options.device))
    if workstation and options.operator == "web":
        check_port("--web-port", options.web_port)
        check_listen("--web-bind/--web-port", options.web_bind, int(options.web_port))
    if workstation and options.foxglove_port is not None:
        check_port("--foxglove", options.foxglove_port)
        check_listen("--foxglove", getattr(options, "foxglove_bind", "127.0.0.1"),
                     int(options.foxglove_port))


#: what a run folder holds, by kind (``core.params.path_kind_problem``), where it is there
RUN_FOLDER_LAYOUT = {"checkpoints": "folder", "logs": "folder", "params.yaml": "file",
                     "run.yaml": "file", "level.yaml": "file", "run_record.yaml": "file"}


def check_layout(folder: Path) -> None:
    """UsageError naming the first entry of a run folder about to be resumed that is of the
    wrong kind (``logs`` made a file by hand: the start failed after it was recorded)."""
    from lightplace_ros.core.params import path_kind_problem
    for name, want in RUN_FOLDER_LAYOUT.items():
        path = folder / name
        if path.exists() or path.is_symlink():
            problem = path_kind_problem(path, want)
            if problem:
                raise UsageError(f"run folder {folder}: {name} {problem}; it was changed by "
                                 f"hand: put it back, or start a new run")


def hold_run_folder(args, folder, rehearsal: bool | None = None) -> "object":
    """Lock the run folder ``folder`` for this command until it exits (UsageError naming the
    holder when a graph runs on it); says so when it takes over a dead holder's lock. With
    ``rehearsal`` (a resume) the folder's kind is checked first: the other command's folder is
    refused as such, held or not."""
    import atexit

    from lightplace_ros.cli.console import status
    from lightplace_ros.core.field.run_folder import (RunFolderError, acquire_lock,
                                                      check_kind_of, describe_holder)
    folder = Path(folder).expanduser().resolve()
    if not folder.is_dir():
        return None          # prepare_run says what it is not
    try:
        if rehearsal is not None:
            check_kind_of(folder, "rehearsal" if rehearsal else "field")
            check_layout(folder)
        lock = acquire_lock(folder, " ".join(["lightplace", *sys.argv[1:]]))
    except RunFolderError as exc:
        raise UsageError(str(exc)) from None
    atexit.register(lock.release)
    if lock.taken_over:
        status(args, f"took over the lock of {describe_holder(lock.taken_over)}: that process "
                     f"is no longer running")
    return lock


# --- speak during it: what the run waits for, on the screen -------------------------------
#: a node's log line as the launcher echoes it: ``[node] [WARN] [stamp] [logger]: message``
_LOG_LINE = re.compile(r"^\[([\w/]+)\] \[(WARN|ERROR|FATAL)\] \[[0-9.]+\] \[[^\]]*\]: (.*)$")
#: a problem that lasts is shown again at most this often (the nodes repeat it more often)
SHOW_AGAIN_S = 10.0


class WaitingLines:
    """Turns the nodes' WARN and ERROR log lines into screen lines (``node: WARN: ...``), each
    kind of line (its text without numbers and a quoted line at its end) at most once per
    ``SHOW_AGAIN_S``: what
    the run waits for (no pose, a silent or unreadable sensor, lines that never match) is on
    the screen, one line each, repeated while it lasts, without ``-v``."""

    def __init__(self, clock=None):
        import time
        self.clock = clock or time.monotonic
        self.shown: dict[tuple[str, str], float] = {}

    def __call__(self, line: str) -> str | None:
        found = _LOG_LINE.match(line)
        if found is None:
            return None
        node, level, message = found.groups()
        key = (node, re.sub(r"[0-9.]+", "#", re.sub(r"'[^']*'$", "'...'", message)))
        now = self.clock()
        if now - self.shown.get(key, -SHOW_AGAIN_S) < SHOW_AGAIN_S:
            return None
        self.shown[key] = now
        return f"{node}: {level}: {message}"
