"""``lightplace bench``: a table (or JSON) of component costs; rows over their budget are
marked ``OVER``.

Prints on stdout the machine line and one row per component (measured, budget, ``OVER``, note),
or with ``--json`` one object (``machine``, ``rows`` with ``over_budget``); a status line on
stderr says how many rows with a budget are over it. Writes no file. Exits 0 once every group
ran, rows over their budget included (they are a finding, not an error).
"""
from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
from dataclasses import asdict

from lightplace_ros.bench import BENCH_MODULES, BenchRow
from lightplace_ros.cli.console import progress_bar, status


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions, smaller cases")
    parser.add_argument("--only", nargs="+", choices=BENCH_MODULES, help="run only these groups")


def _format(value: float, unit: str) -> str:
    if unit == "exponent":
        return f"{'n^' + format(value, '.2f'):>11}"
    if unit == "bytes":
        return f"{value / 2**30:8.2f} GiB" if value >= 2**30 else f"{value / 2**20:8.1f} MiB"
    return _format_seconds(value)


def _format_seconds(seconds: float) -> str:
    if seconds < 1e-3:
        return f"{seconds * 1e6:8.1f} us"
    if seconds < 1.0:
        return f"{seconds * 1e3:8.2f} ms"
    return f"{seconds:8.2f} s "


def over_budget(row: BenchRow) -> bool:
    return row.budget_seconds is not None and row.seconds > row.budget_seconds


def run(args: argparse.Namespace) -> int:
    rows: list[BenchRow] = []
    groups = args.only or BENCH_MODULES
    with progress_bar(args, len(groups), "bench", "group") as bar:
        for name in groups:
            bar.set_postfix_str(name)
            module = importlib.import_module(f"lightplace_ros.bench.{name}")
            rows.extend(module.rows(quick=args.quick))
            bar.update(1)
    machine = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    if args.json:
        print(json.dumps({"machine": machine, "rows": [{**asdict(r), "over_budget": over_budget(r)}
                                                       for r in rows]}, indent=2))
        return 0
    width = max([len(r.component) for r in rows] + [9])
    print(f"machine: {machine}")
    print(f"{'component':<{width}}  {'measured':>11}  {'budget':>11}  {'':4}  note")
    for r in rows:
        budget = _format(r.budget_seconds, r.unit) if r.budget_seconds is not None else ""
        mark = "OVER" if over_budget(r) else ""
        print(f"{r.component:<{width}}  {_format(r.seconds, r.unit)}  {budget:>11}  {mark:4}  {r.note}")
    over = sum(map(over_budget, rows))
    status(args, f"{over} of {sum(r.budget_seconds is not None for r in rows)} rows with a budget "
                 "are over it" if over else "every row with a budget is within it")
    return 0
