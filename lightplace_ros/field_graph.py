"""The field-mission node graph and its run folder: one description for every way it starts.

``ros2 launch lightplace_ros field.launch.py`` (a full ROS install: ``launch/field.launch.py``
turns :func:`field_nodes` into launch_ros ``Node`` actions), ``lightplace field`` and
``lightplace rehearse`` (pip installs: :func:`field_specs` for ``lightplace_ros.launcher``) all
start the same nodes with the same parameters, so a rehearsal is the real day's graph with
three stand-ins:

- the Kobuki driver -> ``kobuki`` (``kobuki_standin_node``: Twist in, Odometry out);
- the lux sensor's microcontroller -> ``simulated_lux`` (the simulated truth of the seeded room
  written to a pseudo-terminal, which the unchanged ``serial_lux`` driver reads);
- the person placing the lights -> ``operator`` (``scripted_operator_node``), unless the real
  prompt is wanted (``operator="prompt"``: start ``lightplace operator`` in a terminal).

With ``operator="web"`` (a real run or a rehearsal) the graph also serves the operator page
(``lightplace operator --web``) on ``web_bind``:``web_port``, for the phone of the person
placing the lights; its URL (with the token off localhost) is in the operator's log. With
``foxglove_port`` the graph serves every topic live to the Foxglove app
(``nodes/foxglove_bridge_node.py``; a full ROS install can run foxglove_bridge instead).

A run folder (:func:`prepare_run`) holds everything one field run leaves: ``params.yaml`` (the
settings used: the params file as it was when the run started), ``run.yaml`` (the run's
options), ``checkpoints/`` (every stateful node's), ``bag_N.mcap`` (one bag per start: a
resumed graph publishes its whole history again, so the newest bag holds the whole run),
``logs/start_N/`` and, at the end, ``field_result.json`` and ``field_result.png``. Resuming a folder
starts the same graph on the same files: every node continues from its checkpoint.
"""
from __future__ import annotations

import datetime as _dt
import re
import shutil
import sys
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

from lightplace_ros.core.node_rules import MAX_TIME_SCALE  # its one definition (re-exported)
from lightplace_ros.launcher import NodeSpec

#: where run folders go unless ``runs_dir`` says otherwise
DEFAULT_RUNS_DIR = Path("~/lightplace_runs")
RESULT_FILE = "field_result.json"
PARAMS_FILE = "params.yaml"
OPTIONS_FILE = "run.yaml"
#: the symlink the simulated lux sensor makes to its pseudo-terminal (rehearsal)
LUX_LINK = "lux_sensor"
OPERATORS = ("scripted", "prompt", "web")


class FieldRunError(ValueError):
    """A run folder or option that cannot be used (the message says why)."""


def is_local_address(host: str) -> bool:
    """Whether ``host`` is the loopback address only this machine reaches."""
    import ipaddress
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def foxglove_refusal(host: str, allow_remote: bool, allow_flag: str) -> str | None:
    """Why the live Foxglove view may not listen on ``host``, or None: the foxglove-sdk server
    takes no token or password (only TLS), so an address beyond this machine needs the user's
    explicit ``allow_flag``; it serves no publishing or services, so it can be read, not used to
    drive the robot."""
    if not host.strip():
        return "give the live view an address, e.g. 127.0.0.1 or 0.0.0.0"
    if is_local_address(host) or allow_remote:
        return None
    return (f"the Foxglove server has no token or password, so anyone who reaches {host} "
            f"could read every topic; add {allow_flag} to serve it anyway (on a network you "
            f"trust), or keep 127.0.0.1 and use an SSH tunnel")


def foxglove_line(host: str, port: int) -> str:
    """Where the live view is, with a warning when it is served beyond this machine."""
    line = f"Foxglove live view: ws://{host}:{port}"
    if not is_local_address(host):
        line += (" (WARNING: served beyond this machine without a token: anyone who reaches "
                 "this port can read every topic)")
    return line


@dataclass(frozen=True)
class FieldNode:
    """One node of the field graph: its name, console script (``ros2 run``), module
    (``python -m``), the host that runs it, whether it keeps a checkpoint, and the command
    line arguments before the ROS ones."""
    name: str
    executable: str
    module: str
    robot: bool
    checkpointed: bool = False
    arguments: tuple[str, ...] = ()


def _node(name: str, stem: str, robot: bool, checkpointed: bool = False,
          module: str | None = None) -> FieldNode:
    return FieldNode(name, f"lightplace_{stem}", f"lightplace_ros.nodes.{module or stem + '_node'}",
                     robot, checkpointed)


#: the real day's graph, in start order (the recorder first, so it sees every message)
FIELD_GRAPH = (
    _node("recorder", "recorder", robot=False),
    _node("turtlebot_bridge", "turtlebot_bridge", robot=True, checkpointed=True),
    _node("serial_lux", "serial_lux", robot=True),
    _node("light_sensor", "light_sensor", robot=True, checkpointed=True),
    _node("belief", "belief", robot=False),
    _node("planner", "planner", robot=False, checkpointed=True),
    _node("placer", "placer", robot=False, checkpointed=True),
    _node("field_survey", "field_survey", robot=False, checkpointed=True),
)
#: what a rehearsal adds: stand-ins of the base, the sensor and the operator
STAND_INS = (
    _node("kobuki", "kobuki_standin", robot=True, checkpointed=True),
    _node("simulated_lux", "simulated_lux", robot=True),
)
SCRIPTED_OPERATOR = _node("operator", "scripted_operator", robot=False)
#: the node whose exit 0 ends the run: it has written the result
FINISHER = "field_survey"


@dataclass(frozen=True)
class FieldOptions:
    """How a field run is started (saved in the run folder's ``run.yaml``)."""
    rehearsal: bool = False
    survey: bool = True
    #: a survey at scale: at most this many cells (0: every cell), every k-th column and row
    survey_budget: int = 0
    survey_stride: int = 1
    #: stand-ins run this many times faster than real time (rehearsal only)
    time_scale: float = 1.0
    #: who answers the light requests: the scripted operator (rehearsal only), the terminal
    #: prompt started by hand, or the operator page served by the graph
    operator: str = "prompt"
    web_bind: str = "127.0.0.1"    # the operator page's address (another one needs its token)
    web_port: int = 8642
    #: serve every topic live to the Foxglove app on this port (None: no live view)
    foxglove_port: int | None = None
    #: the live view's address (beyond this machine only when the user allowed it: the
    #: Foxglove server takes no token; ``cli/field.py`` ``foxglove_bind``)
    foxglove_bind: str = "127.0.0.1"
    device: str = ""               # the lux sensor's serial device; '' = the params file's
    #: the simulated sensor's noise (model units; rehearsal only)
    sensor_noise_std: float = 1.0
    #: the system that runs (core.settings.SYSTEMS: its belief, trigger and parameter, placer
    #: override the params file's for every node); '' = the params file's settings
    system: str = ""
    #: the room (a level name or file, e.g. field-no-unknown); '' = the params file's level
    level: str = ""

    def mission_overrides(self) -> dict:
        """The mission parameters the options set for every node (system and level; the
        level's grid too, ``grid_nx`` and ``grid_ny``, which every node checks against its
        level, so a room of another size needs no params file of its own; a level that does
        not load is left to the nodes' own refusal)."""
        from lightplace_ros.core.light.scenario import load_level
        from lightplace_ros.core.settings import system_settings
        values = system_settings(self.system) if self.system else {}
        if self.level:
            values["level"] = self.level
            try:
                values["grid_nx"], values["grid_ny"] = (int(n) for n in load_level(self.level).grid)
            except ValueError:
                pass
        return values

    @classmethod
    def from_file(cls, path: Path) -> "FieldOptions":
        """The options a run folder's ``run.yaml`` holds, checked; FieldRunError naming the
        file and the entry (an unknown or mistyped one: the file was edited by hand)."""
        from lightplace_ros.core.params import read_yaml
        try:
            data = read_yaml(path)
        except ValueError as exc:
            raise FieldRunError(str(exc)) from None
        if not isinstance(data, dict):
            raise FieldRunError(f"{path}: expected a mapping of option: value, got "
                                f"{type(data).__name__}")
        known = {f.name: f for f in fields(cls)}
        unknown = sorted(str(k) for k in data if k not in known)
        if unknown:
            raise FieldRunError(f"{path}: unknown option(s) {', '.join(unknown)}; a run folder's "
                                f"options are {', '.join(known)}")
        for name, value in data.items():
            default = known[name].default
            kinds = (int, float) if isinstance(default, float) else \
                (int,) if isinstance(default, int) and not isinstance(default, bool) else \
                (type(None), int) if default is None else (type(default),)
            wrong = isinstance(value, bool) and bool not in kinds
            if wrong or not isinstance(value, kinds):
                raise FieldRunError(f"{path}: {name} must be "
                                    f"{' or '.join(k.__name__ for k in kinds)}, got {value!r}")
        try:
            return cls(**data).validate()
        except (TypeError, ValueError) as exc:
            raise FieldRunError(f"{path}: {exc}") from None

    def validate(self) -> "FieldOptions":
        from lightplace_ros.core.node_rules import TIME_SCALE
        problem = TIME_SCALE.problem(float(self.time_scale))
        if problem:      # the stand-ins' rule: they would refuse it at their start
            raise FieldRunError(f"time_scale {problem}")
        if self.time_scale != 1.0 and not self.rehearsal:
            raise FieldRunError("time_scale applies to rehearsals only: a real robot runs in "
                                "real time")
        if self.operator not in OPERATORS:
            raise FieldRunError(f"operator must be one of {', '.join(OPERATORS)}, "
                                f"got {self.operator!r}")
        if self.operator == "scripted" and not self.rehearsal:
            raise FieldRunError("the scripted operator is a rehearsal's: a real run is "
                                "answered by the prompt or the operator page (operator web)")
        if not 0 <= int(self.web_port) <= 65535:
            raise FieldRunError(f"web_port must be 0..65535, got {self.web_port}")
        if int(self.survey_budget) < 0 or int(self.survey_stride) < 1:
            raise FieldRunError(f"survey_budget must be >= 0 and survey_stride >= 1, got "
                                f"{self.survey_budget} and {self.survey_stride}")
        if not self.sensor_noise_std >= 0:
            raise FieldRunError(f"sensor_noise_std must be >= 0, got {self.sensor_noise_std}")
        from lightplace_ros.core.settings import SYSTEMS
        if self.system and self.system not in SYSTEMS:
            raise FieldRunError(f"system must be one of {', '.join(SYSTEMS)} (or '' for the "
                                f"params file's settings), got {self.system!r}")
        return self


@dataclass(frozen=True)
class FieldRun:
    """A prepared run folder: where each file of the run goes."""
    folder: Path
    options: FieldOptions
    bag: Path
    resumed: bool = False
    parameters: dict = field(default_factory=dict)   # the params file's content
    run_id: str = ""           # every checkpoint of the run carries it ('' = an older folder)
    notes: tuple[str, ...] = ()    # what a resume says (an original changed since the start)
    start: int = 1             # this start's number, from the folder's record

    @property
    def params_file(self) -> Path:
        return self.folder / PARAMS_FILE

    @property
    def result_file(self) -> Path:
        return self.folder / RESULT_FILE

    @property
    def log_dir(self) -> Path:
        """This start's node logs (``logs/start_N``, N the start's number in the record)."""
        return self.folder / "logs" / f"start_{self.start}"

    def checkpoint(self, node: str) -> Path:
        return self.folder / "checkpoints" / f"{node}.json"

    def node_setting(self, node: str, name: str, default=None):
        """A parameter of ``node`` in the run's params file (its own section, then ``/**``)."""
        for section in (node, "/**"):
            values = (self.parameters.get(section) or {}).get("ros__parameters") or {}
            if name in values:
                return values[name]
        return default


def prepare_run(params_file: str | Path, options: FieldOptions,
                runs_dir: str | Path = DEFAULT_RUNS_DIR, resume: str | Path | None = None,
                now: _dt.datetime | None = None, overrides: dict | None = None) -> FieldRun:
    """:func:`_prepare_run`; a new folder it made is removed again when it fails (no empty
    run folder is left by a refusal)."""
    from lightplace_ros.core.field.run_folder import RunFolderError
    made: list[Path] = []
    try:
        return _prepare_run(params_file, options, runs_dir, resume, now, overrides, made)
    except (FieldRunError, RunFolderError) as exc:
        for folder in made:
            shutil.rmtree(folder, ignore_errors=True)
        raise FieldRunError(str(exc)) from None


def _prepare_run(params_file, options, runs_dir, resume, now, overrides,
                 made: list[Path]) -> FieldRun:
    """A new timestamped run folder under ``runs_dir`` holding a copy of ``params_file`` (with
    ``overrides`` set for every node) and the options, or with ``resume`` that run's folder as
    it was left (its own settings and options: ``params_file``, ``options`` and ``overrides``
    are then not used; ``options.rehearsal`` must be the folder's kind). The folder's record
    (``core/field/run_folder.py``) says its kind, run id and starts; a resume checks its
    settings are unedited and its checkpoints are this run's. Raises FieldRunError."""
    import yaml

    from lightplace_ros.core.field import run_folder

    from lightplace_ros.core.params import read_yaml
    if resume:
        folder = Path(resume).expanduser().resolve()
        if not (folder / PARAMS_FILE).is_file() or not (folder / OPTIONS_FILE).is_file():
            raise FieldRunError(f"{folder} is not a field run folder (no {PARAMS_FILE} and "
                                f"{OPTIONS_FILE} in it)")
        record = run_folder.read_record(folder)
        try:
            saved_options = read_yaml(folder / OPTIONS_FILE)
        except ValueError as exc:     # an unreadable run.yaml: not judged a field run
            raise FieldRunError(f"{folder}: cannot tell its kind ({exc})") from None
        saved_kind = run_folder.folder_kind(folder, record, saved_options
                                            if isinstance(saved_options, dict) else None)
        run_folder.check_kind(folder, saved_kind, "rehearsal" if options.rehearsal else "field")
        if (folder / RESULT_FILE).exists():
            raise FieldRunError(f"{folder} has finished: {folder / RESULT_FILE} is written")
        asked, options = options, FieldOptions.from_file(folder / OPTIONS_FILE)
        for name in ("system", "level"):    # a resumed run keeps its system and room
            wanted, saved = getattr(asked, name), getattr(options, name)
            if wanted and wanted != saved:
                ran = repr(saved) if saved else "the params file's"
                raise FieldRunError(f"{folder} ran with {ran} {name}: a resumed run keeps "
                                    f"its {name}, so {name} {wanted!r} cannot be used with it")
        if record is None:       # a folder from before records: adopted as it is now
            record = run_folder.adopted_record(folder, saved_kind)
        notes = run_folder.check_settings(folder, record)
        run_folder.check_checkpoints(folder, record.get("run_id", ""))
    else:
        options.validate()
        source = Path(params_file)
        if not source.is_file():
            raise FieldRunError(f"params file {source}: no such file")
        stamp = (now or _dt.datetime.now()).strftime("%Y-%m-%d_%H-%M-%S")
        kind = "rehearsal" if options.rehearsal else "field"
        base = Path(runs_dir).expanduser().resolve()
        folder = base / f"{kind}_{stamp}"
        suffix = 1
        while folder.exists():
            suffix += 1
            folder = base / f"{kind}_{stamp}_{suffix}"
        try:
            (folder / "checkpoints").mkdir(parents=True)
            made.append(folder)
        except OSError as exc:
            raise FieldRunError(f"cannot create the run folder in {base}: "
                                f"{exc.strerror or exc}") from None
        overrides = {**(overrides or {}), **options.mission_overrides()}
        if overrides:
            try:
                parameters = read_yaml(source)
            except ValueError as exc:
                raise FieldRunError(f"params file {exc}") from None
            everyone = parameters.setdefault("/**", {}).setdefault("ros__parameters", {})
            everyone.update(overrides)
            for section in parameters.values():   # a node's own setting would beat /**
                own = (section or {}).get("ros__parameters") if isinstance(section, dict) else None
                if isinstance(own, dict):
                    own.update({k: v for k, v in overrides.items() if k in own})
            (folder / PARAMS_FILE).write_text(yaml.safe_dump(parameters, sort_keys=False))
        else:
            shutil.copyfile(source, folder / PARAMS_FILE)   # as it was, comments and all
        (folder / OPTIONS_FILE).write_text(yaml.safe_dump(asdict(options), sort_keys=False))
        levels = run_folder.copy_levels(folder, folder / PARAMS_FILE)
        record = run_folder.new_record(folder, kind, source, levels, now)
        notes = []
    (folder / "checkpoints").mkdir(exist_ok=True)
    try:
        parameters = read_yaml(folder / PARAMS_FILE)
    except ValueError as exc:
        raise FieldRunError(f"params file {exc}") from None
    check_parameter_sections(parameters, folder / PARAMS_FILE)
    start = run_folder.start_number(folder, record)
    run_folder.record_start(folder, record, start, " ".join(["lightplace", *sys.argv[1:]]))
    return FieldRun(folder, options, folder / f"bag_{start}.mcap", bool(resume), parameters,
                    run_id=record.get("run_id", ""), notes=tuple(notes), start=start)


def check_parameter_sections(parameters, path: Path) -> None:
    """FieldRunError unless ``parameters`` (a params file's content) is ROS's shape: a mapping
    of node name (or ``/**``) to ``{ros__parameters: {name: value}}``."""
    if not isinstance(parameters, dict):
        raise FieldRunError(f"params file {path}: expected a mapping of node: ros__parameters: "
                            f"..., got {type(parameters).__name__}")
    for section, body in parameters.items():
        values = body.get("ros__parameters") if isinstance(body, dict) else None
        if not isinstance(values, dict):
            raise FieldRunError(f"params file {path}: section {section!r} must be a mapping "
                                f"holding ros__parameters: {{name: value}}, got {body!r}"[:300])


def start_numbers(folder: Path) -> list[int]:
    """The starts a run folder has had, from its bags: ``bag_N.mcap`` is start N's
    (``bag_N.k.mcap``: its recorder restarted within the start)."""
    return sorted({int(match.group(1)) for p in folder.glob("bag_*.mcap")
                   if (match := BAG_NAME.fullmatch(p.name))})


#: the bags a run folder's recorder writes, ``bag_N.mcap`` and ``bag_N.k.mcap``; any other
#: file (a copy such as ``bag_1 (copy).mcap``) is not one of its starts
BAG_NAME = re.compile(r"bag_([0-9]+)(?:\.[0-9]+)?\.mcap")


def field_nodes(options: FieldOptions, part: str = "all") -> list[FieldNode]:
    """The nodes of the field graph (rehearsal: with the stand-ins), those of the robot laptop
    (``part="robot"``) or of the workstation (``"workstation"``)."""
    nodes = list(FIELD_GRAPH)
    if options.rehearsal:
        nodes[1:1] = STAND_INS      # before the bridge and the driver that read them
    if options.operator == "scripted":
        nodes.append(SCRIPTED_OPERATOR)
    elif options.operator == "web":
        nodes.append(FieldNode("operator", "lightplace", "lightplace_ros.cli", robot=False,
                               arguments=("operator", "--web", "--bind", options.web_bind,
                                          "--port", str(options.web_port))))
    if options.foxglove_port is not None:
        nodes.append(_node("foxglove_bridge", "foxglove_bridge", robot=False))
    if part == "all":
        return nodes
    return [node for node in nodes if node.robot == (part == "robot")]


def node_parameters(run: FieldRun, node: FieldNode) -> dict:
    """What ``node`` gets beyond the run's params file: its checkpoint, the run folder's
    files, and in a rehearsal what ties the stand-ins to the room and to the time scale."""
    options = run.options
    values: dict = {"checkpoint_file": str(run.checkpoint(node.name))} if node.checkpointed else {}
    if node.checkpointed and run.run_id:
        values["run_id"] = run.run_id
    scale = float(options.time_scale)
    if node.name == "recorder":
        values.update(output=str(run.bag), mission_metadata=True)
    elif node.name == "field_survey":
        values.update(result_file=str(run.result_file), survey=options.survey,
                      survey_budget=int(options.survey_budget),
                      survey_stride=int(options.survey_stride),
                      simulated_truth=options.rehearsal)
    elif node.name == "serial_lux":
        if options.rehearsal:
            values["device"] = str(run.folder / LUX_LINK)
        elif options.device:
            values["device"] = options.device
    elif node.name == "turtlebot_bridge" and options.rehearsal:
        # the controller converges with a rate >= 5 x the time scale (test_bridge_routes); a
        # robot driving time_scale times faster is no pose jump
        values.update(control_rate_hz=min(100.0, 20.0 * scale), pose_jump_speed=0.7 * scale)
    elif node.name == "kobuki":
        x, y = _start_position(run)
        values.update(x=x, y=y, time_scale=scale)
    elif node.name == "simulated_lux":
        values.update(_grid_frame(run))
        values.update(device_link=str(run.folder / LUX_LINK), time_scale=scale,
                      noise_std=float(options.sensor_noise_std),
                      cycle=int(run.node_setting("light_sensor", "buffer_size", 15)),
                      sensor_intensity_constant=float(run.node_setting(
                          "light_sensor", "sensor_intensity_constant", 3070.811)))
    elif node.name == "operator" and options.operator == "scripted":
        values["time_scale"] = scale
    elif node.name == "foxglove_bridge":
        values.update(host=options.foxglove_bind, port=int(options.foxglove_port))
    return values


def _grid_frame(run: FieldRun) -> dict:
    """The bridge's grid transform (where the grid's corner is in the odometry frame)."""
    return {name: float(run.node_setting("turtlebot_bridge", name, 0.0))
            for name in ("grid_origin_x", "grid_origin_y", "grid_yaw")}


def _start_position(run: FieldRun) -> tuple[float, float]:
    """Where the rehearsal's robot stands at the start, in the odometry frame: the seeded start
    cell's centre, through the bridge's grid transform."""
    from lightplace_ros.core.field.pose_source import GridFrame
    from lightplace_ros.core.light.scenario import make_scenario
    setting = lambda name, default: run.node_setting("kobuki", name, default)  # noqa: E731
    scenario = make_scenario(setting("level", "field"), int(setting("env_seed", 1)),
                             int(setting("seed", 0)), setting("regime", "default"))
    frame = GridFrame(*_grid_frame(run).values())
    x, y = frame.from_grid(*scenario.world.cell_centres[scenario.start_cell])
    return float(x), float(y)


def write_node_parameters(run: FieldRun, nodes: list[FieldNode]) -> Path:
    """``node_parameters`` of ``nodes`` as a params file in the run folder (one section per
    node), for ``ros2 launch``: launch_ros hands a parameter dict over as a ``/**`` section,
    which the params file's own node section (``serial_lux: device``) would beat, so the
    rehearsal's sensor link or a run's checkpoint paths would be ignored. A node section of a
    later file wins. The file also records what each node of the run got."""
    import yaml
    path = run.folder / "node_params.yaml"
    path.write_text(yaml.safe_dump({node.name: {"ros__parameters": node_parameters(run, node)}
                                    for node in nodes if node_parameters(run, node)},
                                   sort_keys=False))
    return path


#: action server -> its clients: a goal the server had accepted dies with it and its result
#: never comes, so a restarted client sends it again (from its checkpoint)
GOAL_CLIENTS = {"turtlebot_bridge": ("planner", "field_survey"), "operator": ("placer",)}


def field_specs(run: FieldRun, part: str = "all") -> list[NodeSpec]:
    """The pip launcher's node specs of the run: every node reads the run's params file,
    then its own parameters; the survey's exit 0 ends the run. Every node is respawned when
    it dies (each resumes from its checkpoint or from the others' history topics), an action
    server with its clients (``GOAL_CLIENTS``, those of this part); the operator prompt, which
    needs a terminal, is no node of the graph."""
    nodes = field_nodes(run.options, part)
    names = {node.name for node in nodes}
    return [NodeSpec(name=node.name, params_file=str(run.params_file),
                     parameters=node_parameters(run, node),
                     on_exit="shutdown" if node.name == FINISHER else "fail", respawn=True,
                     restart_with=tuple(c for c in GOAL_CLIENTS.get(node.name, ()) if c in names),
                     **({"command": [sys.executable, "-m", node.module, *node.arguments]}
                        if node.arguments else {"module": node.module}))
            for node in nodes]

