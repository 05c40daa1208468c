#!/usr/bin/env python3
"""Tabulate a test run's costs: ``LIGHTPLACE_TEST_COSTS=F scripts/test.sh ...`` writes one JSON
line per test (test/conftest.py); ``scripts/test_costs.py F [--top N]`` prints the total wall
and CPU time, the CPU share of each test file, and the N costliest tests."""
from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("costs", help="the LIGHTPLACE_TEST_COSTS file of a run")
    parser.add_argument("--top", type=int, default=25, help="how many tests to list (25)")
    args = parser.parse_args(argv)
    try:
        with open(args.costs, encoding="utf-8") as lines:
            rows = [json.loads(line) for line in lines if line.strip()]
    except (OSError, ValueError) as error:
        print(f"test_costs: {args.costs}: {error}", file=sys.stderr)
        return 2
    by_file: dict[str, list[float]] = defaultdict(lambda: [0.0, 0.0, 0])
    for row in rows:
        cost = by_file[row["test"].split("::")[0]]
        cost[0] += row["wall_s"]
        cost[1] += row["cpu_s"]
        cost[2] += 1
    wall = sum(r["wall_s"] for r in rows)
    cpu = sum(r["cpu_s"] for r in rows)
    print(f"{len(rows)} tests: {wall:.0f} s of test time, {cpu:.0f} s of CPU "
          "(this process and reaped children)")
    print(f"\n{'wall s':>8} {'cpu s':>8} {'tests':>6}  file")
    for name, (w, c, n) in sorted(by_file.items(), key=lambda kv: -kv[1][0]):
        print(f"{w:8.1f} {c:8.1f} {n:6d}  {name}")
    print(f"\n{'wall s':>8} {'cpu s':>8}  test")
    for row in sorted(rows, key=lambda r: -r["wall_s"])[:args.top]:
        print(f"{row['wall_s']:8.1f} {row['cpu_s']:8.1f}  {row['test']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
