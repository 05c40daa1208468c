"""``lightplace bench``: a table (or JSON) of component costs."""
from __future__ import annotations

import argparse
import importlib
import json
import platform
import os
from dataclasses import asdict

from lightplace_ros.bench import BENCH_MODULES, BenchRow


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions, smaller cases")
    parser.add_argument("--only", nargs="+", choices=BENCH_MODULES, help="run only these groups")


def _format_seconds(seconds: float) -> str:
    if seconds < 1e-3:
        return f"{seconds * 1e6:8.1f} us"
    if seconds < 1.0:
        return f"{seconds * 1e3:8.2f} ms"
    return f"{seconds:8.2f} s "


def run(args: argparse.Namespace) -> int:
    rows: list[BenchRow] = []
    for name in args.only or BENCH_MODULES:
        try:
            module = importlib.import_module(f"lightplace_ros.bench.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"lightplace_ros.bench.{name}":
                raise
            continue
        rows.extend(module.rows(quick=args.quick))
    machine = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    if args.json:
        print(json.dumps({"machine": machine, "rows": [asdict(r) for r in rows]}, indent=2))
        return 0
    width = max([len(r.component) for r in rows] + [9])
    print(f"machine: {machine}")
    print(f"{'component':<{width}}  {'median':>11}  {'budget':>11}  note")
    for r in rows:
        budget = _format_seconds(r.budget_seconds) if r.budget_seconds is not None else ""
        print(f"{r.component:<{width}}  {_format_seconds(r.seconds)}  {budget:>11}  {r.note}")
    return 0
