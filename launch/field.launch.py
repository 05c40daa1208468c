"""Field mission on a Turtlebot2: ``ros2 launch lightplace_ros field.launch.py`` (robot laptop).

Starts the field graph of ``lightplace_ros.field_graph`` (the same nodes and parameters as
``lightplace field`` and ``lightplace rehearse``): recorder, Turtlebot bridge (``odom`` in,
``commands/velocity`` out: the Kobuki driver's topics), serial lux driver, ingestion, belief,
planner, placer and the final survey, all reading one params file (default: the field config
folder's, where ``lightplace calibrate`` writes, else the package's params/field.yaml). Every start gets a run folder, printed at start: a new timestamped one under
``runs_dir``, or with ``resume:=<run folder>`` that run, continued from its checkpoints. The
launch ends with exit 0 once the survey has written ``field_result.json``. A node that dies
while the mission runs is started again alone after a second (it resumes from its checkpoint),
with the clients of its action goals (``GOAL_CLIENTS``), at most ``MAX_RESPAWNS`` (3) times; a
fourth death, or an exit 0 or 2 (a bad parameter), ends the launch with exit 1
(``lightplace_ros.launch_rules``).

Not started here: the Kobuki driver (``ros2 launch kobuki_node kobuki_node-launch.py``) and the
operator prompt, which needs a terminal (``ros2 run lightplace_ros lightplace operator
--params-file <run folder>/params.yaml``). ``rehearsal:=true`` replaces the driver, the sensor and
the operator with stand-ins (``time_scale:=`` runs them faster; ``operator:=prompt`` keeps the
real prompt). ``operator:=web`` serves the operator page from the launch (for a phone; with
``web_bind:=0.0.0.0`` its URL and token are in the operator's output). ``device:=`` overrides the params file's ``serial_lux.device`` only when given.
``part:=robot`` starts only the robot laptop's nodes, ``part:=workstation`` the others.
``system:=baseline`` (or ``proposed``, ``proposed-improved``) runs that system and ``level:=``
that room (``field-no-unknown``): docs/field-day.md, "The paper's four field runs".
The nodes run in the environment's ``ROS_DOMAIN_ID`` (0 when unset), as the Kobuki driver does.
``ros2 launch lightplace_ros field.launch.py --show-args`` lists every argument with its default.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, LogInfo, OpaqueFunction
from launch_ros.actions import Node

from lightplace_ros.field_graph import (DEFAULT_RUNS_DIR, FINISHER, GOAL_CLIENTS, FieldOptions,
                                        field_nodes, foxglove_refusal, prepare_run,
                                        write_node_parameters)
from lightplace_ros.field_config import field_level, field_params_file
from lightplace_ros.launch_rules import PART_ARGUMENT, RESPAWN, run_rules
from lightplace_ros.ros_env import enclave

_TRUE = ("true", "1", "yes")


def _foxglove_bind(arg) -> str:
    """foxglove_bind:=, refused beyond this machine without foxglove_allow_remote:=true."""
    refusal = foxglove_refusal(arg["foxglove_bind"], arg["foxglove_allow_remote"].lower() in _TRUE,
                               "foxglove_allow_remote:=true")
    if refusal:
        raise RuntimeError(f"foxglove_bind:={arg['foxglove_bind']}: {refusal}")
    return arg["foxglove_bind"]


#: the run folder's lock, held while this launch runs (core/field/run_folder.py)
_HELD: list = []


def _hold(folder):
    """Lock the run folder (RuntimeError naming the holder when a graph runs on it)."""
    from pathlib import Path

    from lightplace_ros.core.field.run_folder import RunFolderError, acquire_lock
    folder = Path(folder).expanduser().resolve()
    if not folder.is_dir():
        return None                       # prepare_run says what it is not
    try:
        _HELD.append(acquire_lock(folder, "ros2 launch lightplace_ros field.launch.py"))
    except RunFolderError as exc:
        raise RuntimeError(str(exc)) from None
    return _HELD[-1]


def _graph(context):
    arg = context.launch_configurations
    rehearsal = arg["rehearsal"].lower() in _TRUE
    options = FieldOptions(rehearsal=rehearsal, survey=arg["survey"].lower() in _TRUE,
                           survey_budget=int(arg["survey_budget"]),
                           survey_stride=int(arg["survey_stride"]),
                           time_scale=float(arg["time_scale"]),
                           operator=arg["operator"] or ("scripted" if rehearsal else "prompt"),
                           web_bind=arg["web_bind"], web_port=int(arg["web_port"]),
                           foxglove_port=int(arg["foxglove_port"]) if arg["foxglove_port"]
                           else None,
                           foxglove_bind=_foxglove_bind(arg),
                           device=arg["device"], system=arg["system"],
                           level=field_level(arg["level"], arg["config_dir"] or None)
                           if arg["level"] else "")
    params_file = arg["params_file"] or field_params_file(arg["config_dir"] or None)
    resume = arg["resume"] or None
    held = _hold(resume) if resume else None      # before the folder is touched
    run = prepare_run(params_file, options, arg["runs_dir"], resume)
    held = held or _hold(run.folder)
    specs = field_nodes(run.options, arg["part"])
    own = str(write_node_parameters(run, specs))    # after the params file, so it wins
    nodes = [Node(package="lightplace_ros", executable=node.executable, name=node.name,
                  arguments=list(node.arguments), output="screen",
                  ros_arguments=["--enclave", enclave(node.name)],
                  parameters=[str(run.params_file), own], **RESPAWN)
             for node in specs]
    by_name = {spec.name: node for node, spec in zip(nodes, specs)}
    finisher = by_name.get(FINISHER)
    clients = {by_name[server]: [by_name[c] for c in names if c in by_name]
               for server, names in GOAL_CLIENTS.items() if server in by_name}
    verb = "resuming" if run.resumed else "new"
    return [LogInfo(msg=f"field run folder ({verb}): {run.folder}"), *nodes,
            *run_rules(nodes, finisher, result_file=str(run.result_file), respawned=True,
                       restart_with=clients)]


def generate_launch_description() -> LaunchDescription:
    arguments = (
        ("params_file", "", "ROS params file of the field mission ('' = the config folder's "
                            "field.yaml, else the package's params/field.yaml)"),
        ("config_dir", "", "the field config folder `lightplace config init` makes and "
                           "`lightplace calibrate` writes ('' = $LIGHTPLACE_CONFIG_DIR, else "
                           "~/.config/lightplace)"),
        ("runs_dir", str(DEFAULT_RUNS_DIR), "where new run folders are made"),
        ("resume", "", "a run folder to continue (its own settings are used)"),
        ("survey", "true", "survey every free cell after the last step"),
        ("survey_budget", "0", "survey at most this many cells, spread over the free cells "
                               "(0 = every cell)"),
        ("survey_stride", "1", "survey every k-th column and row of cells (1 = every cell)"),
        ("rehearsal", "false", "stand-ins for the base, the lux sensor and the operator"),
        ("time_scale", "1.0", "rehearsal: stand-ins run this many times faster"),
        ("operator", "", "who answers the light requests: prompt (run `lightplace operator`; "
                         "a real run's default), web (the operator page, served here) or "
                         "scripted (a rehearsal's default)"),
        ("web_bind", "127.0.0.1", "operator:=web: the page's address (another needs its token)"),
        ("web_port", "8642", "operator:=web: the page's TCP port"),
        ("foxglove_port", "", "serve every topic live to the Foxglove app on this port ('' = "
                              "no; a full ROS install can run foxglove_bridge instead)"),
        ("foxglove_bind", "127.0.0.1", "foxglove_port:=: the live view's address (another, "
                                       "e.g. 0.0.0.0 for a second laptop, needs "
                                       "foxglove_allow_remote:=true)"),
        ("foxglove_allow_remote", "false", "let foxglove_bind:= serve beyond this machine: the "
                                           "Foxglove server has no token, anyone reaching the "
                                           "port can read every topic"),
        ("device", "", "serial device of the lux sensor ('' = the params file's)"),
        ("system", "", "proposed, baseline or proposed-improved: its belief, trigger and "
                       "placer override the params file's ('' = the params file's settings)"),
        ("level", "", "the room: field (two unknown lights), field-no-unknown or a level "
                      "file ('' = the params file's)"),
    )
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=description)
          for name, default, description in arguments),
        PART_ARGUMENT,
        OpaqueFunction(function=_graph),
    ])
