"""``lightplace field-study --out DIR``: the paper's four field runs, rehearsed over seeds.

Runs proposed and baseline in the room with no unknown lights (level ``field-no-unknown``) and
in the room with two (``field``), for run seeds 0..N-1, each as one ``lightplace rehearse``
(stand-ins at ``--time-scale``, its own ROS domain), one at a time on this machine (``--engine
local``) or as Ray tasks (``--engine ray [--address HOST:PORT]``), each run folder under
DIR/runs/. Then writes DIR/results.csv, DIR/results.json, the four runs of one seed side by
side (DIR/seed_<s>/field_report.png and .md, as ``lightplace field-report``) and DIR/summary.md:
every run, proposed vs baseline per room with paired intervals, and the paper's field claims as
statements that hold or fail (``lightplace_ros.experiments.field_study``).

A re-run resumes: finished runs are kept, a stopped one is continued from its folder, and the
settings are DIR/study.json's (other settings flags for the same DIR are refused).
``--report-only`` runs nothing and redraws the report from DIR. ``--quick``: one seed, 3 steps
and a survey of 4 cells, time scale 5. Prints the plan, a progress bar, what ran or failed and
the files on stderr. Exits 0 when every run finished, 1 when some failed (a re-run continues them), 2 for a
bad flag, other settings for an existing study or a ``--report-only`` without finished runs.
"""
from __future__ import annotations

import argparse
import sys
import types
from pathlib import Path

from lightplace_ros.cli import checks
from lightplace_ros.cli.boundary import CommandFailed, UsageError

#: one seed, three steps, four cells surveyed, time scale 5 (20 stalled the stand-ins under
#: a load of 30 on 2 CPUs): the whole study in a few minutes
QUICK = {"seeds": 1, "steps": 3, "time_scale": 5.0, "survey_budget": 4}
#: the paper's 70 steps and its survey of every cell, at the stand-ins' highest time scale
FULL = {"seeds": 2, "steps": 70, "time_scale": 20.0, "survey_budget": 0}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="the study folder (run folders, results, figure, summary.md)")
    parser.add_argument("--quick", action="store_true",
                        help=f"a tiny study ({QUICK['seeds']} seed, {QUICK['steps']} steps, a "
                             f"survey of {QUICK['survey_budget']} cells)")
    parser.add_argument("--seeds", type=checks.positive_int,
                        help=f"run seeds 0..N-1 (default {FULL['seeds']}; quick {QUICK['seeds']})")
    parser.add_argument("--steps", type=checks.positive_int,
                        help=f"mission steps (default {FULL['steps']}; quick {QUICK['steps']})")
    from lightplace_ros.core.node_rules import TIME_SCALE
    parser.add_argument("--time-scale", type=checks.ruled(TIME_SCALE),
                        help=f"stand-ins run this many times faster than real time, <= 20 "
                             f"(default {FULL['time_scale']:g})")
    parser.add_argument("--survey-budget", type=checks.non_negative_int, metavar="N",
                        help=f"survey at most N cells, 0: every cell (default 0; quick "
                             f"{QUICK['survey_budget']})")
    parser.add_argument("--engine", choices=("local", "ray"), default="local",
                        help="one rehearsal at a time here (default) or Ray tasks (the ray "
                             "extra; every host must see --out)")
    parser.add_argument("--address", metavar="HOST:PORT",
                        help="with --engine ray: the cluster's head (default: a local Ray "
                             "instance)")
    parser.add_argument("--report-only", action="store_true",
                        help="run nothing; results and summary from the finished runs in --out")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from lightplace_ros.cli.console import progress_bar
    from lightplace_ros.experiments import field_study as fs

    if args.address and args.engine != "ray":
        raise UsageError("--address needs --engine ray")
    preset = QUICK if args.quick else FULL
    explicit = args.quick or any(getattr(args, k) is not None
                                 for k in ("steps", "time_scale", "survey_budget"))
    requested = fs.StudySettings(
        steps=args.steps or preset["steps"],
        time_scale=args.time_scale or preset["time_scale"],
        survey_budget=preset["survey_budget"] if args.survey_budget is None else args.survey_budget)
    out = Path(args.out).expanduser().resolve()
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {str(args.out)!r} is a file, not a folder")
    try:
        settings = fs.settled_settings(out, requested, explicit)
    except fs.StudyError as exc:
        raise UsageError(str(exc)) from None
    seeds = args.seeds or (None if explicit else fs.saved_seeds(out)) or preset["seeds"]
    specs = fs.study_runs(settings, seeds, out)
    if args.report_only and not fs.finished_rows(specs):
        raise UsageError(f"--report-only: {out} holds no finished run of this study")
    checks.output_folder("--out", out)
    engine = fs.LocalRehearsals()
    if args.engine == "ray" and not args.report_only:
        from lightplace_ros.experiments.ray_engine import RayEngine
        try:
            engine = RayEngine(args.address, task=fs.field_task)
        except RuntimeError as exc:
            raise UsageError(str(exc)) from None
    log = lambda message: print(message, file=sys.stderr, flush=True)  # noqa: E731
    log(f"lightplace field-study: {len(fs.ROOMS)} rooms x {len(fs.SYSTEMS)} systems x {seeds} "
        f"seeds -> {len(specs)} rehearsals ({fs._describe(settings)}); {engine.describe()}; "
        f"in {out}")
    code = 0
    if not args.report_only:
        fs.save_settings(out, settings, max(seeds, fs.saved_seeds(out) or 0))
        quiet = types.SimpleNamespace(quiet=args.quiet or args.no_progress)
        todo = sum(fs.run_state(s)[0] != "finished" for s in specs)
        try:
            with progress_bar(quiet, todo, "field runs", "run") as bar:
                report = fs.run_study(specs, engine, bar, log)
        except RuntimeError as exc:
            raise CommandFailed(str(exc)) from None
        except KeyboardInterrupt:
            log("lightplace field-study: finished runs are kept, re-run to continue")
            raise
        log(f"ran {report.executed}, skipped {report.skipped} already finished, "
            f"{len(report.failures)} failed; {report.wall_seconds:.0f} s")
        code = 1 if report.failures else 0
    written = fs.write_report(out, settings, seeds, specs)
    log(f"wrote {', '.join(str(p) for p in written['files'].values())}")
    for claim in fs.field_claims(written["rows"]):
        log(f"{claim.verdict}: {claim.claim}")
    return code
