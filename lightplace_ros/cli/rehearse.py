"""``lightplace rehearse``: the field mission against stand-ins, the day before.

Exactly the graph of ``lightplace field`` (and of ``field.launch.py rehearsal:=true``), with the
Kobuki stand-in for the base, a simulated lux sensor behind a pseudo-terminal for the sensor
(read by the unchanged serial driver) and a scripted operator, or the real prompt with
``--operator prompt``. ``--time-scale`` runs the stand-ins faster than real time. The result
also carries the simulated true RMSE of the surveyed configuration, to check the survey itself.

Prints, writes and exits as ``lightplace field`` does: the run folder first (a ``rehearsal_*``
folder under ``--runs-dir``), then the summary on stdout (or ``--json``), exit 0 once the
survey wrote ``field_result.json``, 1 when a node died (resume the run with ``--resume``), 2 for
a bad flag (``--time-scale`` above 20).
"""
from __future__ import annotations

import argparse

from lightplace_ros.cli import checks
from lightplace_ros.cli.field import add_field_arguments, foxglove_bind, run_field, survey_scale


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_field_arguments(parser, real_robot=False)
    from lightplace_ros.core.node_rules import TIME_SCALE
    parser.add_argument("--time-scale", type=checks.ruled(TIME_SCALE), default=1.0,
                        help="stand-ins run this many times faster than real time (<= 20)")
    parser.add_argument("--operator", choices=("scripted", "prompt", "web"), default="scripted",
                        help="who places the lights: the scripted operator, the real prompt "
                             "(`lightplace operator` in another terminal) or the operator page "
                             "served by this graph")
    parser.add_argument("--sensor-noise", type=checks.non_negative_float, default=1.0,
                        help="the simulated lux sensor's noise std (model units)")
    parser.add_argument("--seed", type=checks.non_negative_int, default=None,
                        help="the run seed: start cell and random streams (default: the params "
                             "file's; the room is env_seed's)")


def run(args: argparse.Namespace) -> int:
    from lightplace_ros.cli.field_flags import refuse_flags_the_run_ignores
    refuse_flags_the_run_ignores(args, True, add_arguments)
    from lightplace_ros.field_graph import FieldOptions
    return run_field(args, FieldOptions(rehearsal=True, survey=not args.no_survey,
                                        **survey_scale(args),
                                        time_scale=args.time_scale, operator=args.operator,
                                        web_bind=args.web_bind, web_port=args.web_port,
                                        foxglove_port=args.foxglove,
                                        foxglove_bind=foxglove_bind(args),
                                        device=args.device, sensor_noise_std=args.sensor_noise))
