"""Node-graph rows: the same mission in-process and through the graph, and the overhead per step.

On a shared machine one in-process run alone varies by tens of percent, so a single in-process
run next to a single graph run measures the load more than the graph. The runs are therefore
interleaved - in-process, graph, in-process - and the graph is compared with the mean of the
two in-process runs that bracket it (a load drift over the three runs cancels to first order).
"""
from __future__ import annotations

import tempfile

from lightplace_ros.bench import BenchRow
from lightplace_ros.core.mission import MissionSettings, run_mission
from lightplace_ros.graph import run_graph


def rows(quick: bool) -> list[BenchRow]:
    settings = MissionSettings(level="A", steps=20 if quick else 100)
    before = run_mission(settings).wall_seconds
    with tempfile.TemporaryDirectory(prefix="lightplace_bench_graph_") as run_dir:
        graph = run_graph(settings, run_dir=run_dir)["wall_seconds"]
    after = run_mission(settings).wall_seconds
    in_process = 0.5 * (before + after)
    overhead = max(graph - in_process, 0.0) / settings.steps
    spread = f"in-process runs before/after {before:.1f} / {after:.1f} s"
    return [
        BenchRow(f"mission through the graph, level A, {settings.steps} steps", graph,
                 2.0 * in_process, f"in-process {in_process:.1f} s (mean; {spread}); "
                 "budget = 2x in-process"),
        BenchRow("graph overhead per step beyond in-process compute", overhead, 0.050,
                 "(graph wall - mean in-process wall) / steps, graph run bracketed by the two "
                 "in-process runs; excludes node start-up"),
    ]
