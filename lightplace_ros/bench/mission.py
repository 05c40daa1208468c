"""Whole-mission rows: in-process missions at levels A and C, with their per-component time."""
from __future__ import annotations

from lightplace_ros.bench import BenchRow
from lightplace_ros.core.mission import MissionSettings, run_mission


def rows(quick: bool) -> list[BenchRow]:
    steps = 20 if quick else 100
    out = []
    for level, budget in (("A", None), ("C", 60.0 if steps == 100 else None)):
        result = run_mission(MissionSettings(level=level, steps=steps))
        parts = ", ".join(f"{k} {v:.1f} s" for k, v in sorted(result.component_seconds.items(),
                                                               key=lambda kv: -kv[1])[:4])
        out.append(BenchRow(f"mission in-process, level {level}, {steps} steps (proposed, improved placer)",
                            result.wall_seconds, budget,
                            f"{len(result.placement_steps)} placements; {parts}"))
    return out
