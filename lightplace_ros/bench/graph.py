"""Node-graph rows: the same mission in-process and through the graph, and the overhead per step."""
from __future__ import annotations

import tempfile

from lightplace_ros.bench import BenchRow
from lightplace_ros.core.mission import MissionSettings, run_mission
from lightplace_ros.graph import run_graph


def rows(quick: bool) -> list[BenchRow]:
    settings = MissionSettings(level="A", steps=20 if quick else 100)
    in_process = run_mission(settings).wall_seconds
    with tempfile.TemporaryDirectory(prefix="lightplace_bench_graph_") as run_dir:
        graph = run_graph(settings, run_dir=run_dir)["wall_seconds"]
    overhead = max(graph - in_process, 0.0) / settings.steps
    return [
        BenchRow(f"mission through the graph, level A, {settings.steps} steps", graph,
                 2.0 * in_process, f"in-process {in_process:.1f} s; budget = 2x in-process"),
        BenchRow("graph overhead per step beyond in-process compute", overhead, 0.050,
                 "(graph wall - in-process wall) / steps; excludes node start-up"),
    ]
