"""``lightplace experiment model|trigger|system|all --out DIR``: paper section VI studies.

Runs the missions of the chosen studies, in every study regime (params/regimes.yaml; --regime
to choose), in parallel worker processes (``--engine local``, the default) or as tasks on a Ray
cluster (``--engine ray [--address HOST:PORT]``), appending one CSV row per finished run to
DIR/runs.csv (a re-run skips the runs already there), then writes the figures and
DIR/summary.md (reference points, per-run metrics, paired bootstrap intervals, the paper's
claims) from every finished run of the panel.

Prints on stderr the plan (arms, environments, seeds, missions, engine), a progress bar, what
ran, was skipped or failed, and the files written. Exits 0 when every mission finished, 1 when
some failed (their rows are missing; a re-run retries them) or the engine failed, 2 for a bad
flag, an ``--address`` without ``--engine ray`` or a ``--report-only`` without finished runs;
after Ctrl-C the finished runs are in the CSV and a re-run resumes.
"""
from __future__ import annotations

import argparse
import sys
import time

from lightplace_ros.cli import checks
from lightplace_ros.cli.boundary import CommandFailed, UsageError

from lightplace_ros.experiments.studies import REGIMES

QUICK = {"envs": 1, "seeds": 1, "steps": 20}
#: the full preset: the paper's 5 environments x 5 seeds (timing: RESULTS.md)
FULL = {"envs": 5, "seeds": 5, "steps": 100}
#: the most missions one experiment may hold (the full panel of every study has a few hundred)
MAX_MISSIONS = 100_000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("study", choices=("model", "trigger", "system", "all"))
    parser.add_argument("--out", required=True, help="output folder (runs.csv, figures, summary.md)")
    parser.add_argument("--envs", type=checks.positive_int, help=f"environments, env seeds 1..N (default: {FULL['envs']}; quick {QUICK['envs']})")
    parser.add_argument("--seeds", type=checks.positive_int, help=f"run seeds 0..N-1 per environment (default: {FULL['seeds']}; quick {QUICK['seeds']})")
    parser.add_argument("--steps", type=checks.positive_int, help=f"steps per mission (default: {FULL['steps']}; quick {QUICK['steps']})")
    parser.add_argument("--regime", action="append", choices=REGIMES,
                        help=f"run only this regime (repeatable; default all: {', '.join(REGIMES)})")
    parser.add_argument("--workers", type=checks.positive_int, help="worker processes, or CPUs "
                        "of the local Ray instance (default: the cpu count)")
    parser.add_argument("--engine", choices=("local", "ray"), default="local",
                        help="local worker processes (default) or Ray tasks (needs the ray extra)")
    parser.add_argument("--address", metavar="HOST:PORT", help="with --engine ray: the cluster's "
                        "head (`ray start --head` prints it); default: a local Ray instance")
    parser.add_argument("--quick", action="store_true", help="a tiny panel (1 env x 1 seed, 20 steps)")
    parser.add_argument("--report-only", action="store_true", help="run nothing; figures and summary from runs.csv")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from lightplace_ros.experiments.figures import make_figures
    from lightplace_ros.experiments.results import ResultsFile
    from lightplace_ros.experiments.runner import LocalEngine, run_missions
    from lightplace_ros.experiments.studies import Panel, all_runs, study_arms
    from lightplace_ros.experiments.summary import write_summary

    preset = QUICK if args.quick else FULL
    panel = Panel(**{k: getattr(args, k) if getattr(args, k) is not None else v
                     for k, v in preset.items()})
    if args.address and args.engine != "ray":
        raise UsageError("--address needs --engine ray")
    if args.address and args.workers:
        raise UsageError("--workers does not apply to a Ray cluster (--address): its size is the "
                         "--num-cpus of its `ray start` commands")
    if args.engine == "ray":
        from lightplace_ros.experiments.ray_engine import RayEngine
        try:
            engine = RayEngine(args.address, args.workers)
        except RuntimeError as exc:
            raise UsageError(str(exc)) from None
    else:
        engine = LocalEngine(args.workers)
    arms = study_arms([args.study], args.regime or REGIMES)
    size = len(arms) * panel.envs * panel.seeds
    if size > MAX_MISSIONS:   # before the list of runs is built (10^10 of them would hang)
        raise UsageError(f"--envs {panel.envs} x --seeds {panel.seeds} x {len(arms)} arms is "
                         f"{size} missions; at most {MAX_MISSIONS} per experiment")
    runs = all_runs(arms, panel)
    out = checks.output_folder("--out", args.out)
    results = ResultsFile(out / "runs.csv")
    if args.report_only and not results.load():   # empty, corrupt or cut off: nothing to show
        raise UsageError(f"--report-only: {results.path} holds no finished run to report on")
    print(f"lightplace experiment {args.study}: {len(arms)} arms (over "
          f"{len(args.regime or REGIMES)} regimes) x {panel.envs} envs x "
          f"{panel.seeds} seeds, {panel.steps} steps -> {len(runs)} distinct missions; "
          f"{engine.describe()}; results in {results.path}", file=sys.stderr, flush=True)
    start = time.perf_counter()
    code = 0
    if not args.report_only:
        try:
            report = run_missions(runs, results, engine=engine,
                                  progress=False if args.no_progress or args.quiet else None)
        except RuntimeError as exc:
            raise CommandFailed(str(exc)) from None
        except KeyboardInterrupt:
            print("lightplace experiment: finished runs are in the CSV, re-run to resume",
                  file=sys.stderr)
            raise
        print(f"ran {report.executed}, skipped {report.skipped} already finished, "
              f"{len(report.failures)} failed; {report.wall_seconds:.0f} s", file=sys.stderr)
        code = 1 if report.failures else 0
    rows = results.load()
    figures = make_figures(arms, panel, rows, out)
    summary = write_summary(out / "summary.md", arms, panel, rows, figures)
    print(f"wrote {summary} and {len(figures)} figures ({time.perf_counter() - start:.0f} s)",
          file=sys.stderr)
    return code
