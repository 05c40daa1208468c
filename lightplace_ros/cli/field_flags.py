"""Flags of ``lightplace field`` / ``rehearse`` that a run cannot take, refused in one line
before anything starts instead of being ignored without a word.

- With ``--resume`` the run keeps the settings it started with (its folder's ``run.yaml`` and
  ``params.yaml``): a flag that would change one of them (``--time-scale``, ``--operator``,
  ``--sensor-noise``, ``--device``, ``--web-port``, ...) or say where a new folder goes
  (``--runs-dir``, but for the folder the run is in; ``--params-file``, ``--config-dir``) is
  refused, naming it.
- A rehearsal reads the simulated sensor behind its pseudo-terminal: ``--device`` (the real
  sensor's serial device) is refused there.
Flags that only say how this start runs (``--domain-id``, ``--timeout``, ``--part``, ``--json``,
``-v``) are taken with ``--resume``.

And the params file's mission settings that every node would refuse at its start
(:func:`check_mission_values`): refused before the graph starts, not after (exit 1, a dead run
folder).
"""
from __future__ import annotations

import argparse
from pathlib import Path

from lightplace_ros.cli.boundary import UsageError

#: the destinations of the flags a resumed run cannot change (``--steps``, ``--seed``,
#: ``--system``, ``--level`` have their own checks)
KEPT_BY_THE_RUN = ("runs_dir", "params_file", "config_dir", "no_survey", "survey_budget",
                   "survey_stride", "device", "web_bind", "web_port", "foxglove", "foxglove_bind",
                   "foxglove_allow_remote", "operator", "time_scale", "sensor_noise")


def _given(args: argparse.Namespace, add_arguments) -> dict[str, str]:
    """dest -> flag of the flags in KEPT_BY_THE_RUN given a value other than their default
    (the defaults of the parser ``add_arguments`` builds, the command's own)."""
    from lightplace_ros.cli.boundary import Parser
    parser = Parser(prog="lightplace")
    add_arguments(parser)
    given = {}
    for action in parser._actions:
        if action.dest in KEPT_BY_THE_RUN and action.option_strings and \
                getattr(args, action.dest, action.default) != action.default:
            given[action.dest] = max(action.option_strings, key=len)
    return given


def refuse_flags_the_run_ignores(args: argparse.Namespace, rehearsal: bool, add_arguments) -> None:
    """UsageError naming the flags this start would ignore (module docstring); ``add_arguments``:
    the command's own (field's or rehearse's), for the flags' defaults."""
    if rehearsal and getattr(args, "device", ""):
        raise UsageError(f"--device {args.device}: a rehearsal reads the simulated sensor (its "
                         f"pseudo-terminal), not a device; --device is for lightplace field")
    given = _given(args, add_arguments)
    page = [given[dest] for dest in ("web_bind", "web_port") if dest in given]
    if page and getattr(args, "operator", None) != "web":
        raise UsageError(f"{' and '.join(page)} serve{'' if len(page) > 1 else 's'} the operator "
                         f"page, which runs only with "
                         f"--operator web: add it, or leave {'them' if len(page) > 1 else 'it'} "
                         f"out")
    if not args.resume:
        return
    if "runs_dir" in given and Path(args.runs_dir).expanduser().resolve() == \
            Path(args.resume).expanduser().resolve().parent:
        del given["runs_dir"]     # it names where the resumed folder is: it agrees
    flags = list(given.values())
    if flags:
        raise UsageError(f"{', '.join(flags)} cannot change a resumed run: it keeps the settings "
                         f"it started with ({args.resume}/run.yaml, params.yaml); resume without "
                         f"{'them' if len(flags) > 1 else 'it'}, or start a new run")


def check_mission_values(params_file, overrides: dict) -> None:
    """UsageError naming the params file, the section and the value, for mission settings every
    node would refuse at its start (``steps: 0``, ``trigger: sometimes``, ``fixed_brightness:
    2``, ...: ``MissionSettings.validate``, the nodes' own check), with ``overrides`` (``--steps``,
    ``--seed``, ``--system``) applied as the run applies them. Types are
    ``field_checks.check_value_types``'s; a value of the wrong type is left to it."""
    from dataclasses import fields, replace

    from lightplace_ros.core.params import read_yaml
    from lightplace_ros.core.settings import MissionError, MissionSettings
    try:
        parameters = read_yaml(params_file)
    except ValueError:
        return                   # the params file checks say why
    sections = parameters if isinstance(parameters, dict) else {}

    def values(section) -> dict:
        body = sections.get(section)
        body = body.get("ros__parameters") if isinstance(body, dict) else None
        return body if isinstance(body, dict) else {}
    names = {f.name for f in fields(MissionSettings)}
    everyone = {**values("/**"), **overrides}
    for section in sections:
        given = {**everyone, **({} if section == "/**" else values(section)), **overrides}
        given = {k: v for k, v in given.items() if k in names}
        try:
            replace(MissionSettings(), **given).validate()
        except MissionError as exc:
            where = "" if section == "/**" else f" (node {section})"
            raise UsageError(f"params file {params_file}{where}: {exc}; every node would refuse "
                             f"it at its start") from None
        except (TypeError, ValueError):
            continue             # a wrong type: check_value_types names it
