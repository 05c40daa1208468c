"""Benchmarks behind ``lightplace bench``.

Each module in ``BENCH_MODULES`` exposes ``rows(quick: bool) -> list[BenchRow]``. A row is a
measured cost, optionally beside the budget the issues set, so the table reads at a glance.
Benchmarks never fail: a slow machine prints a slow number.
"""
from __future__ import annotations

import resource
import time
from dataclasses import dataclass
from typing import Callable

#: modules under lightplace_ros.bench, in table order
BENCH_MODULES = ("lighting", "belief", "planning", "placement", "mission", "graph", "scaling")


@dataclass(frozen=True)
class BenchRow:
    component: str          # what was measured, e.g. "light model, 20 lights, 1 reflection, 13x13"
    seconds: float          # median wall time of one call (bytes when unit is "bytes")
    budget_seconds: float | None = None   # the target from the issues, if any (same unit)
    note: str = ""          # extra context (sizes, memory, errors against the exact model)
    unit: str = "s"         # "s", "bytes" for a peak-memory row, "exponent" for a fitted growth n^k


def median_time(fn: Callable[[], object], repeat: int = 5, warmup: int = 1) -> float:
    """Median wall time of ``fn()`` over ``repeat`` calls after ``warmup`` untimed calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    times.sort()
    return times[len(times) // 2]


def peak_rss_bytes() -> int:
    """This process's peak resident memory (``VmHWM``). Not ``ru_maxrss``: Linux carries that
    across ``exec``, so a child started by a big parent reports the parent's peak."""
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
