"""``lightplace field``: the field mission on the robot, from a pip install (the same graph as
``ros2 launch lightplace_ros field.launch.py``, see ``lightplace_ros.field_graph``).

Every start makes a run folder under ``--runs-dir`` (printed first) holding the settings, the
checkpoints, the bag and the result; ``--resume FOLDER`` continues a stopped run. It ends by
itself once the survey has written ``field_result.json`` (exit 0, the summary on stdout); a
node that dies is restarted alone (the launcher's ``[launcher] ... restarted (k of 3)`` line is
on stderr, also without ``-v``); one that cannot be restarted ends it with exit 1 and the run
can be resumed. ``lightplace rehearse`` is the same command with the stand-ins.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

from lightplace_ros.cli import checks
from lightplace_ros.cli.boundary import CommandFailed, UsageError
from lightplace_ros.cli.console import progress_bar, status
from lightplace_ros.cli.launch import add_isolation_arguments, add_timeout_argument

#: the lines of the nodes' logs the progress bar follows
_PROGRESS = re.compile(r"^\[light_sensor\] .*measured step (\d+)")


def add_field_arguments(parser: argparse.ArgumentParser, real_robot: bool = True) -> None:
    """The flags ``field`` and ``rehearse`` share (``real_robot``: the ROS domain defaults to
    0, the Kobuki driver's, instead of a random one)."""
    from lightplace_ros.cli.launch import RANDOM_DOMAIN, ROBOT_DOMAIN
    from lightplace_ros.field_graph import DEFAULT_RUNS_DIR
    parser.add_argument("--params-file", default=None,
                        help="ROS params file of the field mission (default: the config "
                             "folder's field.yaml, else the package's params/field.yaml)")
    parser.add_argument("--config-dir", default=None,
                        help="the field config folder `lightplace config init` makes and "
                             "`lightplace calibrate` writes (default: $LIGHTPLACE_CONFIG_DIR, "
                             "else ~/.config/lightplace)")
    parser.add_argument("--runs-dir", default=str(DEFAULT_RUNS_DIR),
                        help="where the run folder is made")
    parser.add_argument("--resume", metavar="RUN_FOLDER", default=None,
                        help="continue this stopped run (its own settings are used)")
    parser.add_argument("--steps", type=checks.positive_int, default=None,
                        help="mission steps (default: the params file's)")
    from lightplace_ros.core.settings import SYSTEMS
    parser.add_argument("--system", choices=list(SYSTEMS), default=None,
                        help="the system that runs: its belief, trigger and placer override the "
                             "params file's (docs/concepts.md, The systems; default: the params "
                             "file's settings)")
    parser.add_argument("--level", default=None, metavar="NAME_OR_FILE",
                        help="the room: field (two unknown lights), field-no-unknown, another "
                             "level of params/levels (warehouse57) or a level file; its grid "
                             "replaces the params file's (default: the params file's)")
    parser.add_argument("--no-survey", action="store_true",
                        help="end after the last step, without the final survey")
    parser.add_argument("--survey-budget", type=checks.non_negative_int, default=0, metavar="N",
                        help="survey at most N cells, spread over the free cells (default 0: "
                             "every cell)")
    parser.add_argument("--survey-stride", type=checks.positive_int, default=1, metavar="K",
                        help="survey every K-th column and row of cells (default 1: every cell)")
    parser.add_argument("--device", default="",
                        help="the lux sensor's serial device (default: the params file's)")
    parser.add_argument("--part", choices=("all", "robot", "workstation"), default="all",
                        help="start every node, the robot laptop's, or the workstation's")
    add_isolation_arguments(parser, ROBOT_DOMAIN if real_robot else RANDOM_DOMAIN)
    add_timeout_argument(parser)
    parser.add_argument("--web-bind", default="127.0.0.1", metavar="HOST",
                        help="with --operator web: the page's address (another than localhost "
                             "needs the token printed at start)")
    parser.add_argument("--web-port", type=checks.tcp_port, default=8642, metavar="N",
                        help="with --operator web: the page's TCP port")
    parser.add_argument("--foxglove", nargs="?", type=checks.tcp_port, const=8765,
                        default=None, metavar="PORT",
                        help="serve the run live to the Foxglove app on ws://HOST:PORT "
                             "(default port 8765; HOST: --foxglove-bind)")
    add_foxglove_bind_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_field_arguments(parser)
    parser.add_argument("--operator", choices=("prompt", "web"), default="prompt",
                        help="who answers the light requests: the prompt (`lightplace "
                             "operator` in another terminal) or the operator page, served by "
                             "this graph")


def run(args: argparse.Namespace) -> int:
    from lightplace_ros.cli.field_flags import refuse_flags_the_run_ignores
    from lightplace_ros.field_graph import FieldOptions
    refuse_flags_the_run_ignores(args, False, add_arguments)
    return run_field(args, FieldOptions(survey=not args.no_survey, **survey_scale(args),
                                        device=args.device,
                                        operator=args.operator, web_bind=args.web_bind,
                                        web_port=args.web_port, foxglove_port=args.foxglove,
                                        foxglove_bind=foxglove_bind(args)))


def run_field(args: argparse.Namespace, options) -> int:
    """Prepare the run folder, start the graph, wait for its end, print the result."""
    from lightplace_ros.field_graph import FieldRunError, field_specs, prepare_run
    from lightplace_ros.launcher import Launcher, NodeFailed

    if args.resume and args.steps is not None:
        raise UsageError("--steps cannot change a resumed run (it keeps its own settings)")
    from lightplace_ros.field_config import ConfigError, field_params_file
    try:
        named = args.params_file or field_params_file(args.config_dir)
    except ConfigError as exc:      # a named config folder that is not there: no silent default
        raise UsageError(str(exc)) from None
    params_file = checks.yaml_mapping_file("--params-file", named)
    runs_dir = args.runs_dir if args.resume else checks.folder_to_make("--runs-dir", args.runs_dir)
    overrides = {} if args.steps is None else {"steps": args.steps}
    options = _with_system_and_level(args, options)
    if getattr(args, "seed", None) is not None:      # rehearse --seed
        if args.resume:
            raise UsageError("--seed cannot change a resumed run (it keeps its own settings)")
        overrides["seed"] = args.seed
    rehearsal = options.rehearsal
    domain_id = checks.requested_domain_id(args.domain_id, fallback=None if rehearsal else 0)
    from lightplace_ros.cli.field_checks import check_before_start, hold_run_folder
    if not args.resume:       # before a folder is made (a resume checks its own copies below)
        check_before_start(params_file, options, args.part, bool(args.device))
        from lightplace_ros.cli.field_flags import check_mission_values
        check_mission_values(params_file, {**overrides, **options.mission_overrides()})
    lock = hold_run_folder(args, args.resume, options.rehearsal) if args.resume else None
    try:
        field_run = prepare_run(params_file, options, runs_dir, args.resume, overrides=overrides)
    except FieldRunError as exc:
        raise UsageError(str(exc)) from None
    if lock is None:
        hold_run_folder(args, field_run.folder)
    else:
        check_before_start(field_run.params_file, field_run.options, args.part, False)
    status(args, f"run folder {field_run.folder}" + (" (resumed)" if field_run.resumed else ""))
    status(args, "settings: " + (f"the run folder's copies (params.yaml, run.yaml, the level)"
                                 if field_run.resumed else f"{params_file}"
                                 f"{_level_shown(field_run)}; copied into the run folder"))
    for note in field_run.notes:
        status(args, note)
    status(args, f"ROS_DOMAIN_ID={domain_id} ({_domain_source(args.domain_id, rehearsal)}); "
                 f"resume after a stop with: lightplace "
                 f"{'rehearse' if rehearsal else 'field'} --resume {field_run.folder}; a "
                 f"paused mission with: lightplace resume --domain-id {domain_id}")
    if field_run.options.foxglove_port is not None:
        from lightplace_ros.field_graph import foxglove_line
        status(args, foxglove_line(field_run.options.foxglove_bind,
                                   field_run.options.foxglove_port))
    if field_run.options.operator == "prompt":
        status(args, f"operator: in another terminal, lightplace operator --domain-id "
                     f"{domain_id} --params-file {field_run.params_file}")
    steps = int(field_run.node_setting("planner", "steps", 70))
    echo = (lambda line: print(line, file=sys.stderr, flush=True)) if args.verbose else None
    from lightplace_ros.cli.field_checks import WaitingLines
    waiting_lines = WaitingLines()
    with progress_bar(args, steps, "field", "step") as bar:
        def watch(line: str) -> None:
            if (found := _PROGRESS.match(line)) and int(found.group(1)) > bar.n:
                bar.update(min(int(found.group(1)), steps) - bar.n)
            if echo is not None:
                echo(line)
            elif line.startswith("[operator] operator page:"):
                status(args, line.removeprefix("[operator] "))   # where the phone goes
            elif line.startswith("[launcher] "):
                status(args, line)     # a node restarted: shown without -v too
            elif (waiting := waiting_lines(line)) is not None:
                status(args, waiting)  # what the run waits for (a WARN or ERROR of a node)
        launcher = Launcher(field_specs(field_run, args.part), domain_id=domain_id,
                            run_dir=field_run.log_dir, discovery_range=args.discovery, echo=watch)
        try:
            with launcher:
                result = launcher.run(timeout=args.timeout)
        except NodeFailed as exc:
            result = exc.result
    if not result.ok:
        tail = f"\n{result.stderr_tail}" if result.stderr_tail else ""
        raise CommandFailed(f"{result.message}; logs in {field_run.log_dir}; continue with "
                            f"--resume {field_run.folder}{tail}")
    if args.part == "robot":
        print(f"robot nodes stopped; run folder {field_run.folder}")
        return 0
    outcome = json.loads(field_run.result_file.read_text(encoding="utf-8"))
    if args.json:
        print(json.dumps(outcome))
    else:
        print_field_summary(outcome, field_run.folder)
    return 0


def survey_scale(args: argparse.Namespace) -> dict:
    """``FieldOptions``' survey at scale from ``--survey-budget`` / ``--survey-stride``."""
    if args.no_survey and (args.survey_budget or args.survey_stride != 1):
        raise UsageError("--survey-budget and --survey-stride scale the survey: drop "
                         "--no-survey")
    return {"survey_budget": args.survey_budget, "survey_stride": args.survey_stride}


def _level_shown(field_run) -> str:
    """Where the run's room comes from, for the settings line."""
    import json as _json
    record = field_run.folder / "run_record.yaml"
    try:
        sources = _json.loads(record.read_text(encoding="utf-8")).get("sources", [])
    except (OSError, ValueError):
        return ""
    levels = [s["source"] for s in sources if s.get("copy", "").startswith("level")]
    return f", level {', '.join(levels)}" if levels else ""


def _domain_source(flag_value: int | None, rehearsal: bool) -> str:
    """Why the run is in its domain, for the line that prints it."""
    import os
    if flag_value is not None:
        return "--domain-id"
    if os.environ.get("ROS_DOMAIN_ID", "").strip():
        return "$ROS_DOMAIN_ID"
    return ("a random domain of its own: a rehearsal is isolated" if rehearsal else
            "ROS's default, as the Kobuki driver beside it; set ROS_DOMAIN_ID for both to change")


def add_foxglove_bind_arguments(parser: argparse.ArgumentParser) -> None:
    """``--foxglove-bind HOST`` and ``--foxglove-allow-remote`` (the live view off this machine)."""
    parser.add_argument("--foxglove-bind", default="127.0.0.1", metavar="HOST",
                        help="with --foxglove: the address the live view listens on (default "
                             "127.0.0.1, this machine only; another, e.g. 0.0.0.0 for a second "
                             "laptop, needs --foxglove-allow-remote)")
    parser.add_argument("--foxglove-allow-remote", action="store_true",
                        help="let --foxglove-bind serve beyond this machine: the Foxglove server "
                             "has no token or password, so anyone who reaches the port can read "
                             "every topic (it cannot send any)")


def foxglove_bind(args: argparse.Namespace) -> str:
    """The live view's address, checked: UsageError for a bind beyond this machine without
    ``--foxglove-allow-remote`` (foxglove-sdk's server takes no token), or for the bind flags
    without ``--foxglove``."""
    from lightplace_ros.field_graph import foxglove_refusal
    host = args.foxglove_bind
    if args.foxglove is None and (host != "127.0.0.1" or args.foxglove_allow_remote):
        raise UsageError("--foxglove-bind and --foxglove-allow-remote serve the live view: add "
                         "--foxglove")
    refusal = foxglove_refusal(host, args.foxglove_allow_remote, "--foxglove-allow-remote")
    if refusal:
        raise UsageError(f"--foxglove-bind {host!r}: {refusal}")
    return host


def _with_system_and_level(args: argparse.Namespace, options):
    """``options`` with ``--system`` and ``--level`` (the level checked: it loads and fits in
    memory), UsageError otherwise. A level of another size than the params file's room
    (``--level warehouse57`` with the field params file) brings its grid
    (``FieldOptions.mission_overrides``): no params file of its own is needed."""
    from dataclasses import replace

    from lightplace_ros.field_config import field_level
    level = ""
    if args.level is not None:
        level = field_level(args.level, args.config_dir)
        checks.level_that_fits("--level", level)
    return replace(options, system=args.system or "", level=level)


def print_field_summary(result: dict, folder: Path) -> None:
    """The few numbers a person wants after a field run, and where the rest is."""
    summary = result.get("summary") or {}
    route = result.get("route") or {}
    if summary.get("n_cells"):
        print(f"surveyed {summary['n_cells']} cells ({route.get('length_m', 0):.1f} m): RMSE "
              f"{summary['rmse']:.3f} (belief predicted {summary['predicted_rmse']:.3f}), median "
              f"|error| {summary['median_abs_error']:.3f}, upper quartile "
              f"{summary['upper_quartile_abs_error']:.3f}, max {summary['max_abs_error']:.3f}")
        if "simulated_true_rmse" in summary:
            print(f"simulated true RMSE of the surveyed configuration: "
                  f"{summary['simulated_true_rmse']:.3f}")
    else:
        print("no survey: the result holds the mission's final belief only")
    if result.get("unreached"):
        print(f"unreached cells: {[u['cell'] for u in result['unreached']]}")
    print(f"result: {folder / 'field_result.json'} and {folder / 'field_result.png'}")
