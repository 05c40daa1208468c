"""The mission half of the scaling table (``bench/scaling.py``): a short default mission on a
size's level in this process, and its rows.

A step's compute is what the mission times per step (``MissionResult.step_seconds``): the
belief update with every marginal, the trigger, the planner snapshot and the plan (issue 34's
per-step budget); a step with a placement also holds the re-configuration (placement, simulated
truth, the belief's new configuration), which has a budget of its own, so the per-step median
and 95th percentile are over the steps without one. Beside those wall times, the process CPU
time of each whole step (``time.process_time`` between two steps: every thread of this
process, the simulated reading and the RMSE too), as the machine may be shared.
"""
from __future__ import annotations

import os
import time

import numpy as np

from lightplace_ros.bench import BenchRow, peak_rss_bytes

#: the per-step components, in table order
STEP_COMPONENTS = ("belief", "trigger", "snapshot", "planning")
#: what a re-configuration step adds to a plain one
PLACEMENT_COMPONENTS = ("placement", "simulated truth", "prediction")


def _median_p95(values) -> tuple[float, float]:
    values = np.asarray(list(values) or [0.0], dtype=float)
    return float(np.median(values)), float(np.percentile(values, 95))


def measure(level: str, steps: int) -> dict:
    """Run the mission on ``level`` (a name or a level file) in this process; its costs as
    plain data."""
    from lightplace_ros.core.mission import MissionSettings, run_mission
    clocks = [(time.perf_counter(), time.process_time())]
    result = run_mission(MissionSettings(level=level, steps=steps),
                         progress=lambda step: clocks.append((time.perf_counter(),
                                                              time.process_time())))
    per_step = result.step_seconds
    whole = [(b[0] - a[0], b[1] - a[1]) for a, b in zip(clocks[1:], clocks[2:])]
    plain = [i for i, s in enumerate(per_step) if "placement" not in s]
    placements = [s["placement"] for s in per_step if "placement" in s]
    initial = result.component_seconds.get("placement", 0.0) - sum(placements)
    step, step_p95 = _median_p95(sum(per_step[i].get(c, 0.0) for c in STEP_COMPONENTS)
                                 for i in plain)
    # clocks[i + 1] follows step i + 1; whole[i - 1] is step i + 1 without step 1's start
    cpu, cpu_p95 = _median_p95(whole[i - 1][1] for i in plain if i)
    wall, wall_p95 = _median_p95(whole[i - 1][0] for i in plain if i)
    return {
        "free_cells": _free_cells(level),
        "steps": steps, "plain_steps": len(plain),
        "step": step, "step_p95": step_p95,
        "components": {c: _median_p95(per_step[i].get(c, 0.0) for i in plain)
                       for c in STEP_COMPONENTS},
        "step_cpu": cpu, "step_cpu_p95": cpu_p95, "step_wall": wall, "step_wall_p95": wall_p95,
        "placement": float(np.median(placements)) if placements else initial,
        "placements": len(placements), "initial_placement": initial,
        "reconfiguration_step": float(np.median([sum(s.values()) for s in per_step
                                                 if "placement" in s] or [0.0])),
        "scenario": result.component_seconds.get("scenario", 0.0),
        "basis": result.component_seconds.get("transport basis", 0.0),
        "peak_bytes": peak_rss_bytes(),
        "load": list(os.getloadavg()),
    }


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.1f} ms"


def mission_rows(size: int, got: dict | str, budget: dict) -> list[BenchRow]:
    """The rows of one size's mission, ``got`` from ``measure`` (or the line saying why there
    is none); ``budget``: issue 34's, at the sizes that have one."""
    name = f"scaling {size}x{size}"
    if isinstance(got, str):
        return [BenchRow(f"{name}: mission", float("nan"), None, got)]
    parts = {q: ", ".join(f"{c} {_ms(v[q])}" for c, v in got["components"].items())
             for q in (0, 1)}
    load = "load {:.1f} {:.1f} {:.1f}".format(*got["load"]) if "load" in got else "load unknown"
    return [
        BenchRow(f"{name}: compute per step, median of {got['plain_steps']} without a placement",
                 got["step"], budget.get("step"),
                 f"{got['free_cells']} free cells; {parts[0]}; process CPU per whole step "
                 f"{_ms(got['step_cpu'])} (wall {_ms(got['step_wall'])}); {load}"),
        BenchRow(f"{name}: compute per step, 95th percentile", got["step_p95"],
                 budget.get("step_p95"),
                 f"{parts[1]} (each component's own); process CPU per whole step "
                 f"{_ms(got['step_cpu_p95'])} (wall {_ms(got['step_wall_p95'])})"),
        BenchRow(f"{name}: one placement in the mission (median of {got['placements']})",
                 got["placement"], None,
                 f"a re-configuration step {got['reconfiguration_step']:.2f} s; initial "
                 f"placement {got['initial_placement']:.2f} s; world set-up: scenario "
                 f"{got['scenario']:.1f} s, light model set-up {got['basis']:.1f} s"),
        BenchRow(f"{name}: peak memory of the mission process", got["peak_bytes"],
                 budget.get("memory"), "VmHWM of its process", unit="bytes"),
    ]


def _free_cells(level: str) -> int:
    """Free cells of the default mission's world on ``level`` (env seed 1, run seed 0)."""
    from lightplace_ros.core.light.scenario import make_scenario
    return int(make_scenario(level, 1, 0).world.free_cells.size)
