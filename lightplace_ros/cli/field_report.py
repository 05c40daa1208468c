"""``lightplace field-report RUN_FOLDER... --out DIR``: field runs side by side.

Reads each run folder's ``field_result.json`` (and ``run.yaml``) and writes into ``--out``
``field_report.png`` (the desired map; each run's measured light with its placed lights and, in
a rehearsal, the unknown lights; the point-based absolute error of every run as box plots on
one axis), ``field_report.md`` and ``field_report.json`` (per run: folder, system, room, RMSE,
median, upper quartile and max |error|, cells measured, re-configurations, operator time, run
time). Prints the Markdown table on stdout. Exits 0 with the files written, 2 for a folder
without ``field_result.json`` or runs that are not comparable (another desired map, other boxes
or another grid: the line names the difference and the two folders), before ``--out`` is made.
"""
from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_folder", nargs="+",
                        help="finished field or rehearsal run folders (field_result.json in each)")
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="where field_report.png, .md and .json are written (made if missing)")
    parser.add_argument("--title", default="Field runs", help="the figure's and table's title")


def run(args: argparse.Namespace) -> int:
    from lightplace_ros.cli import checks
    from lightplace_ros.cli.boundary import UsageError
    from lightplace_ros.core.field.field_report import (FieldReportError, cells_note,
                                                        field_table, load_field_runs,
                                                        table_markdown)
    try:
        runs = load_field_runs(args.run_folder)
    except FieldReportError as exc:
        raise UsageError(str(exc)) from None
    out = checks.output_folder("--out", args.out)
    from lightplace_ros.field_report import write_field_report   # matplotlib: only now
    paths = write_field_report(runs, out, title=args.title)
    print(table_markdown(field_table(runs), args.title, cells_note(runs)), end="")
    print(f"\nwritten: {', '.join(str(p) for p in paths.values())}")
    return 0
