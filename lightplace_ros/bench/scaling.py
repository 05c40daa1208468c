"""Scaling table: how a mission's costs grow with the map, at 13, 25, 40 and 80 cells a side.

Each size runs a short default mission in its own process (so its peak memory is its own),
on level A scaled by area to that grid (``core.light.scenario.scaled_level``; at 40 the
``warehouse40`` level file). Per size: the median compute of one step (belief update, trigger
statistic, planner snapshot, plan), by component; the median placement of its
re-configurations; the one-off world set-up (scenario, transport basis); and the peak resident
memory.
Budgets (issue 17) apply at 40x40: 100 ms per step, 5 s per placement, 2 GB peak.
A size ``lightplace mission`` refuses (``core.footprint.grid_refusal``) gets one row with the
refusal line and how long the command took to give it; one whose mission does not finish within
``TIMEOUT_SECONDS`` gets a row saying so.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import resource
import subprocess
import sys
import tempfile
from dataclasses import fields
from pathlib import Path

import numpy as np
import yaml

from lightplace_ros.bench import BenchRow

SIZES = (13, 25, 40, 80)
QUICK_SIZES = (13, 25)
STEPS, QUICK_STEPS = 30, 10
TIMEOUT_SECONDS = 900
#: issue 17's budgets, at 40x40
BUDGETS = {40: {"step": 0.100, "placement": 5.0, "memory": 2 * 2**30}}
#: the per-step components, in table order
STEP_COMPONENTS = ("belief", "trigger", "snapshot", "planning")


@contextlib.contextmanager
def level_for(size: int):
    """The level of a size: a built-in name or level file, else a scaled level written to a
    temporary file of its own (the mission settings name levels by name or path), removed on
    leaving. Only the bench process writes it: the child that measures a size gets its path,
    so a child killed (timeout, signal) leaves nothing behind."""
    from lightplace_ros.core.light.scenario import LEVELS, scaled_level
    if size in (13, 40):
        yield "A" if size == 13 else "warehouse40"
        return
    level = scaled_level(LEVELS["A"], (size, size))
    data = {f.name: getattr(level, f.name) for f in fields(level)
            if f.name != "source" and getattr(level, f.name) is not None}
    data = {k: list(v) if isinstance(v, tuple) else v for k, v in data.items()}
    handle, name = tempfile.mkstemp(prefix=f"lightplace_bench_level_{size}_", suffix=".yaml")
    path = Path(name)
    try:
        with open(handle, "w", encoding="utf-8") as out:
            yaml.safe_dump(data, out)
        yield str(path)
    finally:
        path.unlink(missing_ok=True)


def measure(level: str, steps: int) -> dict:
    """Run the mission on ``level`` (a name or a level file) in this process; its costs as
    plain data."""
    from lightplace_ros.core.mission import MissionSettings, run_mission
    result = run_mission(MissionSettings(level=level, steps=steps))
    free_cells = _free_cells(level)
    per_step = result.step_seconds
    plain = [s for s in per_step if "placement" not in s]
    placements = [s["placement"] for s in per_step if "placement" in s]
    initial = result.component_seconds.get("placement", 0.0) - sum(placements)
    return {
        "free_cells": free_cells,
        "steps": steps,
        "step": float(np.median([sum(s.values()) for s in per_step])),
        "components": {c: float(np.median([s.get(c, 0.0) for s in plain] or [0.0]))
                       for c in STEP_COMPONENTS},
        "placement": float(np.median(placements)) if placements else initial,
        "placements": len(placements), "initial_placement": initial,
        "reconfiguration_step": float(np.median([sum(s.values()) for s in per_step
                                                 if "placement" in s] or [0.0])),
        "scenario": result.component_seconds.get("scenario", 0.0),
        "basis": result.component_seconds.get("transport basis", 0.0),
        "peak_bytes": peak_rss_bytes(),
    }


def peak_rss_bytes() -> int:
    """This process's peak resident memory (``VmHWM``). Not ``ru_maxrss``: Linux carries that
    across ``exec``, so a child started by a big parent reports the parent's peak."""
    with open("/proc/self/status", encoding="ascii") as status:
        for line in status:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def _free_cells(level: str) -> int:
    """Free cells of the default mission's world on ``level`` (env seed 1, run seed 0)."""
    from lightplace_ros.core.light.scenario import make_scenario
    return int(make_scenario(level, 1, 0).world.free_cells.size)


def _refused(level: str) -> str | None:
    """The line ``lightplace mission`` refuses this level with, and how long that took, or
    None when it runs."""
    import time
    start = time.perf_counter()
    if not _grid_refused(level):
        return None
    done = subprocess.run([sys.executable, "-m", "lightplace_ros.cli", "mission", "--level",
                           level], capture_output=True, text=True)
    return (f"refused in {time.perf_counter() - start:.2f} s (exit {done.returncode}): "
            f"{done.stderr.strip().splitlines()[-1]}")


def _grid_refused(level: str) -> bool:
    """Whether ``lightplace mission`` refuses this level (the check its ``--level`` gets,
    ``core.footprint.level_refusal``)."""
    from lightplace_ros.core.footprint import level_refusal
    from lightplace_ros.core.light.scenario import load_level
    return level_refusal(load_level(level)) is not None


def _run_size(size: int, steps: int) -> dict | str:
    """``measure`` in a child process: its result, or a line saying why there is none."""
    with level_for(size) as level:
        refused = _refused(level)
        if refused:
            return refused
        try:
            done = subprocess.run([sys.executable, "-m", "lightplace_ros.bench.scaling", level,
                                   str(steps)], capture_output=True, text=True,
                                  timeout=TIMEOUT_SECONDS)
        except subprocess.TimeoutExpired:
            return f"did not finish {steps} steps within {TIMEOUT_SECONDS} s"
    if done.returncode != 0:
        lines = done.stderr.strip().splitlines() or ["no output"]
        return f"failed: {lines[-1]}"
    return json.loads(done.stdout.strip().splitlines()[-1])


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.1f} ms"


def rows(quick: bool) -> list[BenchRow]:
    out = []
    steps = QUICK_STEPS if quick else STEPS
    for size in QUICK_SIZES if quick else SIZES:
        got = _run_size(size, steps)
        name = f"scaling {size}x{size}"
        if isinstance(got, str):
            out.append(BenchRow(f"{name}: mission", float("nan"), None, got))
            continue
        budget = BUDGETS.get(size, {})
        parts = ", ".join(f"{c} {_ms(v)}" for c, v in got["components"].items())
        out += [
            BenchRow(f"{name}: compute per step (median of {got['steps']})", got["step"],
                     budget.get("step"), f"{got['free_cells']} free cells; steps without a "
                     f"placement: {parts}; a re-configuration step {got['reconfiguration_step']:.2f} s"),
            BenchRow(f"{name}: one placement (median of {got['placements']} re-configurations)",
                     got["placement"], budget.get("placement"),
                     f"initial placement {got['initial_placement']:.2f} s; world set-up: scenario "
                     f"{got['scenario']:.1f} s, transport basis {got['basis']:.1f} s"),
            BenchRow(f"{name}: peak memory of the mission process", got["peak_bytes"],
                     budget.get("memory"), "VmHWM of its process", unit="bytes"),
        ]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description="one row of the scaling table, as JSON")
    parser.add_argument("level", help="a level name or level file")
    parser.add_argument("steps", type=int)
    args = parser.parse_args()
    print(json.dumps(measure(args.level, args.steps)))


if __name__ == "__main__":
    main()
