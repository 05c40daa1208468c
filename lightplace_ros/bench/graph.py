"""Node-graph rows: the same mission in-process and through the graph, the overhead per step,
and where a step's time goes, hop by hop.

On a shared machine one in-process run alone varies by tens of percent, so a single in-process
run next to a single graph run measures the load more than the graph. The runs are therefore
interleaved - in-process, graph, in-process - and each graph run is compared with the mean of
the two in-process runs that bracket it (a load drift over the three runs cancels to first
order). A machine whose speed changes from one run to the next (seen here: the same in-process
mission in 3.9 s and in 6.5 s minutes apart) still moves one such comparison by more than the
overhead itself, so there are three graph runs per setting, interleaved with four in-process
runs, and the overhead row is their median (the table's wall time and breakdown are the median
run's; ``--quick``: one run).
Each in-process run has a fresh process, as each node has. The overhead per step with the
budget compares the steps themselves: from the end of step 1 to the end of the last step (the
placer's last step report; the in-process loop's progress calls), so what node start-up adds
(every node imports and builds its world in parallel on 2 cores) is a row of its own.

The breakdown comes from the graph run's step trace (``nodes/trace.py``): per step t, the
chain from the planner's goal of step t to its goal of step t+1, each hop the median over the
steps without a re-configuration (and the total of those with one). Hops between two nodes
are transport (serialisation, DDS, the receiver's executor wake-up); hops inside one node are
its compute and publishing. Rows beside the chain run in parallel with it: in a step that
keeps the lights, the trigger's path (belief -> placer -> step report) while the planner plans
ahead on the snapshot; in a re-configuration, the belief's preparation of it while the
configuration is applied.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from lightplace_ros.bench import BenchRow
from lightplace_ros.core.mission import MissionSettings, run_mission
from lightplace_ros.graph import PAIRED_ON_ONE_CPU, cpu_layout, run_graph

#: the events of a step in the order they happen, each (hop label ending there, node, event,
#: which): ``which`` picks the first or last time the event happened in the step, or the next
#: step's. Consecutive events make the hops, which add up to the step.
_START = (None, "planner", "goal sent", "first")
_TO_SNAPSHOT = (
    ("planner -> sim: go_to_cell goal", "sim", "goal received", "first"),
    ("sim: move, read, checkpoint", "sim", "reading published", "first"),
    ("sim -> light sensor -> measurement", "light_sensor", "measurement published", "first"),
    ("light sensor -> belief", "belief", "measurement received", "first"),
    ("belief: update, snapshot", "belief", "snapshot published", "first"),
)
_TO_PLACER = (
    ("belief: maps and viewer messages", "belief", "belief published", "first"),
    ("belief -> placer", "placer", "belief received", "first"),
)
_SEND = ("planner: checkpoint, send", "planner", "goal sent", "next")
#: a step that keeps the lights: the planner plans on the snapshot while the trigger decides
PLAIN_STEP = (_START, *_TO_SNAPSHOT,
              ("belief -> planner: snapshot", "planner", "snapshot received", "first"),
              ("planner: plan ahead of the step report", "planner", "plan done", "first"),
              ("planner: wait for the step report", "planner", "reported", ""), _SEND)
#: the trigger's path of such a step, from the same snapshot, while the planner plans (which
#: takes the report in once its plan is done: the chain's wait is what the report adds)
REPORT_BESIDE = (("belief", "snapshot published", "first"), *_TO_PLACER,
                 ("placer: trigger, checkpoint, report", "placer", "report published", "last"))
RECONFIGURATION_STEP = (_START, *_TO_SNAPSHOT, *_TO_PLACER,
                        ("placer: trigger, placement", "placer", "placement done", "first"),
                        ("placer -> sim: apply_configuration goal", "sim", "apply received", "first"),
                        ("sim: true light, checkpoint", "sim", "applied", "first"),
                        ("sim -> placer: result; configuration out", "placer",
                         "configuration published", "first"),
                        ("placer -> belief: configuration", "belief", "configuration received", "first"),
                        ("belief: adopt the re-configuration, snapshot", "belief", "snapshot published", "last"),
                        ("belief -> planner: snapshot", "planner", "snapshot received", "last"),
                        ("planner: wait for the report", "planner", "ready", ""),
                        # last: the plan made ahead on the old lights' snapshot came first
                        ("planner: plan (or the queue's next cell)", "planner", "plan done", "last"),
                        _SEND)
#: the belief's re-configuration, computed from the placer's announcement while the
#: configuration is applied: it ends before the chain's "configuration received" or delays it
PREPARED_AHEAD = (("placer", "placement done", "first"),
                  ("belief: prepare the re-configuration ahead", "belief", "configuration prepared",
                   "first"))
NODE_PREFIX = "lightplace_"
#: graph runs per mission setting (``--quick``: 1); the overhead row is their median
REPEATS = 3


def read_trace(path: Path) -> dict[tuple[str, str, int], list[float]]:
    """(node, event, step) -> its times, in order, from a trace file."""
    events: dict[tuple[str, str, int], list[float]] = defaultdict(list)
    for line in path.read_text(encoding="ascii").splitlines():
        *name, step, stamp = line.split(" ")
        node, event = name[0].removeprefix(NODE_PREFIX), " ".join(name[1:])
        events[(node, event, int(step))].append(float(stamp))
    return events


def step_hops(events: dict, step: int, chain) -> dict[str, float] | None:
    """The hop durations of one step along ``chain`` (seconds), or None when the trace lacks
    an event of it."""
    def at(node: str, event: str, which: str) -> float | None:
        report = events.get(("planner", "report received", step))
        if event == "ready":   # the planner has both the report and the snapshot it plans on
            snapshot = events.get(("planner", "snapshot received", step))
            return max(report[0], snapshot[-1]) if report and snapshot else None
        if event == "reported":   # the planner has both its plan and the report keeping it
            plan = events.get(("planner", "plan done", step))
            return max(report[0], plan[0]) if report and plan else None
        times = events.get((node, event, step + 1 if which == "next" else step))
        return None if not times else times[-1] if which == "last" else times[0]
    times = [at(*link[-3:]) for link in chain]
    if None in times:
        return None
    return {link[0]: b - a for link, a, b in zip(chain[1:], times, times[1:])}


def breakdown(events: dict, steps: int, chain, which_steps) -> dict[str, float]:
    """Median hop durations along ``chain`` over ``which_steps`` (those of 1..steps-1 traced)."""
    hops = defaultdict(list)
    for step in which_steps:
        if 1 <= step < steps and (got := step_hops(events, step, chain)) is not None:
            for label, seconds in got.items():
                hops[label].append(seconds)
    return {k: float(np.median(v)) for k, v in hops.items()}


def _hop_rows(hops: dict[str, float], kind: str, count: int) -> list[BenchRow]:
    total = sum(hops.values())
    rows = [BenchRow(f"  {kind}: all hops (median of {count} steps)", total, None,
                     "from the planner's goal of one step to its goal of the next")]
    for hop, seconds in hops.items():
        rows.append(BenchRow(f"    hop: {hop}", seconds, None, f"{100 * seconds / total:.0f} %"))
    return rows


def _pinning() -> str:
    """How the graph runs place the node processes on this machine's CPUs."""
    if not cpu_layout(list(PAIRED_ON_ONE_CPU), os.sched_getaffinity(0)):
        return "node processes not pinned"
    return f"{' and '.join(PAIRED_ON_ONE_CPU)} pinned to one CPU, the other nodes to the other"


def _load() -> str:
    return "load {:.1f} {:.1f} {:.1f}".format(*os.getloadavg())


def in_process(settings: MissionSettings) -> dict:
    """One in-process mission in this process: its wall time, and the time from the end of
    step 1 to the end of the last step (the steps the graph's loop time covers too)."""
    ends: list[float] = []
    result = run_mission(settings, progress=lambda step: ends.append(time.perf_counter()))
    return {"wall": result.wall_seconds, "loop": ends[-1] - ends[0]}


def _in_process_child(settings: MissionSettings) -> dict:
    """``in_process`` in a fresh process, like each graph node: no basis or import cached from
    an earlier run of this one (a second run in one process skipped the ~2 s basis build)."""
    done = subprocess.run([sys.executable, "-m", "lightplace_ros.bench.graph",
                           json.dumps(asdict(settings))], capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


@dataclass
class _GraphRun:
    """One graph run and the in-process runs just before and after it."""

    result: dict
    events: dict
    before: dict
    after: dict
    loads: tuple[str, str]     # at the start and at the end of the graph run

    def overhead(self, steps: int) -> float:
        """Seconds per step the graph's steps 2..T took beyond the in-process ones."""
        reports = [self.events[("placer", "report published", step)][-1] for step in (1, steps)]
        return max(reports[1] - reports[0] - self.loop, 0.0) / (steps - 1)

    @property
    def loop(self) -> float:
        return 0.5 * (self.before["loop"] + self.after["loop"])

    @property
    def wall(self) -> float:
        return 0.5 * (self.before["wall"] + self.after["wall"])


def _graph_runs(settings: MissionSettings, repeats: int) -> list[_GraphRun]:
    """in-process, graph, in-process, graph, ..., in-process: each graph run between two."""
    runs, before = [], _in_process_child(settings)
    for _ in range(repeats):
        load = _load()
        with tempfile.TemporaryDirectory(prefix="lightplace_bench_graph_") as run_dir:
            trace = Path(run_dir) / "trace.txt"
            result = run_graph(settings, run_dir=run_dir, trace_file=trace)
            events = read_trace(trace)
        after = _in_process_child(settings)
        runs.append(_GraphRun(result, events, before, after, (load, _load())))
        before = after
    return runs


def _rows_for(settings: MissionSettings, label: str, repeats: int) -> list[BenchRow]:
    runs = _graph_runs(settings, repeats)
    steps = settings.steps
    runs.sort(key=lambda run: run.overhead(steps))
    middle = runs[len(runs) // 2]     # the median run: its wall time and its breakdown
    graph, events = middle.result["wall_seconds"], middle.events
    overheads = ", ".join(f"{1e3 * run.overhead(steps):.1f} ms ({run.loads[0]})" for run in runs)
    rows = [
        BenchRow(f"mission through the graph, {label}", graph, 2.0 * middle.wall,
                 f"in-process {middle.wall:.1f} s (mean of the runs before/after: "
                 f"{middle.before['wall']:.1f} / {middle.after['wall']:.1f} s); budget = 2x "
                 f"in-process; {middle.loads[1]} (at start: {middle.loads[0]}); {_pinning()}"),
        BenchRow(f"graph overhead per step, steps 2-{steps}, {label}", middle.overhead(steps),
                 0.020, f"{_runs_text(len(runs))} (its steps 2-{steps} - those of the "
                 f"in-process runs before/after it) / {steps - 1}: {overheads}"),
        BenchRow(f"graph overhead per step, whole run, {label}",
                 max(graph - middle.wall, 0.0) / steps, None,
                 "(graph wall - in-process wall) / steps, median run: includes what node "
                 "start-up adds"),
    ]
    placed = set(middle.result["placement_steps"])
    plain = [t for t in range(1, steps) if t not in placed]
    if plain:
        rows += _hop_rows(breakdown(events, steps, PLAIN_STEP, plain),
                          "a step without a placement", len(plain))
        rows += _beside_rows(breakdown(events, steps, REPORT_BESIDE, plain),
                             "runs during the plan; the chain waits only for what is left")
    if placed - {0}:
        rows += _hop_rows(breakdown(events, steps, RECONFIGURATION_STEP, placed),
                          "a step with a re-configuration", len(placed - {0}))
        rows += _beside_rows(breakdown(events, steps, PREPARED_AHEAD, placed),
                             "runs during the apply round trip; not in the sum")
    return rows


def _runs_text(count: int) -> str:
    return "one graph run:" if count == 1 else f"median of {count} graph runs, each"


def _beside_rows(hops: dict[str, float], note: str) -> list[BenchRow]:
    return [BenchRow(f"    beside the chain: {hop}", seconds, None, note)
            for hop, seconds in hops.items()]


def rows(quick: bool) -> list[BenchRow]:
    steps, repeats = (20, 1) if quick else (100, REPEATS)
    default = MissionSettings(level="A", steps=steps)
    every = MissionSettings(level="A", steps=steps, trigger="every", trigger_param=1)
    return (_rows_for(default, f"level A, {steps} steps", repeats)
            + _rows_for(every, f"level A, {steps} steps, --trigger every --trigger-param 1",
                        repeats))


if __name__ == "__main__":   # the in-process run of _in_process_child
    print(json.dumps(in_process(MissionSettings(**json.loads(sys.argv[1])))))
