"""Scaling table: how a mission's costs grow with the map, at 13, 25, 40, 57, 80, 100 and 150
cells a side (issue 34).

Every size runs on the realistic warehouse of that side (``core.light.warehouse``: racks in
columns, high-bay lights 5 m apart, a few bright unknown sources, a 10 m light cut-off; at 57
and 100 the level files ``warehouse57`` / ``warehouse100``), each measurement in a process of its
own (so its peak memory is its own):

* the light model and the placer (``measure_light``): the scenario; one predicted map
  (1 reflection) and one truth (5 reflections) of the hall's design configuration (the target
  lights), from a cold cache, each with its error against the exact model (no cut-off) on a
  seeded sample of at most ``ERROR_CELLS`` free cells; the first placement (it computes the
  candidate maps) and a re-configuration after the unknown light is known (warm, from the
  first), with dimmable lights and positions only (brightness 1, the field case); the peak
  resident memory;
* a short default mission (``scaling_steps.measure``, the belief through its interface): the
  median and 95th percentile of the compute of one step (belief update, trigger statistic,
  planner snapshot, plan), by component, with the process CPU time of a step beside them; the
  median placement of its re-configurations; the peak resident memory.

A size ``lightplace mission`` refuses (``core.footprint.grid_refusal``) gets one mission row
with the refusal line and how long the command took to give it; one whose mission does not
finish within ``TIMEOUT_SECONDS`` gets a row saying so. The last rows fit each column's growth
with the free cells n (least squares of log cost on log n over the sizes that ran) and print
the exponent. Budgets (issue 34) apply at 100x100: 100 ms per step (median), 200 ms (95th
percentile), 10 s per re-configuration (belief + placement), 2 GB peak.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from lightplace_ros.bench import BenchRow, peak_rss_bytes
from lightplace_ros.bench.scaling_steps import measure, mission_rows

SIZES = (13, 25, 40, 57, 80, 100, 150)
QUICK_SIZES = (13, 25)
STEPS, QUICK_STEPS = 30, 10
TIMEOUT_SECONDS = 900
#: issue 34's budgets, at 100x100
BUDGETS = {100: {"step": 0.100, "step_p95": 0.200, "placement": 10.0, "memory": 2 * 2**30}}
#: free cells the cut-off maps are compared with the exact model on (seeded sample)
ERROR_CELLS = 400


@contextlib.contextmanager
def level_for(size: int):
    """The level of a size: a built-in name or level file, else a scaled level written to a
    temporary file of its own (the mission settings name levels by name or path), removed on
    leaving. Only the bench process writes it: the child that measures a size gets its path,
    so a child killed (timeout, signal) leaves nothing behind."""
    from lightplace_ros.core.light import warehouse
    from lightplace_ros.core.light.scenario import LEVEL_DIR
    if (LEVEL_DIR / f"warehouse{size}.yaml").is_file() and size != 40:
        yield f"warehouse{size}"
        return
    handle, name = tempfile.mkstemp(prefix=f"lightplace_bench_level_{size}_", suffix=".yaml")
    path = Path(name)
    try:
        with open(handle, "w", encoding="utf-8") as out:
            out.write(warehouse.level_text(size))
        yield str(path)
    finally:
        path.unlink(missing_ok=True)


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


def measure_light(level: str) -> dict:
    """The light model's and the placer's costs on ``level`` in this process, as plain data
    (see the module doc)."""
    from lightplace_ros.core.decision.placement import place_lights
    from lightplace_ros.core.light.lighting import LightModel
    from lightplace_ros.core.light.scenario import INTENSITY_CONSTANT, make_scenario
    from lightplace_ros.core.mission import transport_basis
    start = time.perf_counter()
    scenario = make_scenario(level, 1, 0)
    out = {"scenario": time.perf_counter() - start}
    world, lv = scenario.world, scenario.level
    points = world.cell_centres[world.free_cells]
    design = scenario.target_lights
    sample = np.sort(np.random.default_rng(0).choice(points.shape[0], min(ERROR_CELLS, points.shape[0]),
                                                     replace=False))
    for name, model in (("predicted", scenario.prediction_model()), ("truth", scenario.truth_model())):
        t0 = time.perf_counter()
        value = model.intensity(design, points)
        out[name] = time.perf_counter() - t0
        exact = LightModel(world, model.n_reflections, INTENSITY_CONSTANT, lv.clip_distance)
        reference = exact.intensity(design, points[sample])
        error = value[sample] - reference
        out[f"{name}_error"] = {"rms": float(np.sqrt(np.mean(error ** 2))),
                                "max": float(np.max(np.abs(error))),
                                "mean": float(np.mean(reference))}
    basis = transport_basis(scenario)
    n = lv.n_configured_lights
    zero = np.zeros_like(scenario.desired)
    for mode, fixed in (("brightness", None), ("positions", 1.0)):
        rng = np.random.default_rng(0)
        first = place_lights(world, scenario.desired, zero, n, basis, mode="improved", rng=rng,
                             fixed_brightness=fixed, objective=lv.placement_objective)
        again = place_lights(world, scenario.desired, scenario.unknown, n, basis,
                             mode="improved", rng=rng, initial=first.configuration,
                             fixed_brightness=fixed, objective=lv.placement_objective)
        out[f"first_{mode}"], out[f"reconf_{mode}"] = first.seconds, again.seconds
    out.update(free_cells=int(points.shape[0]), lights=n, cutoff=lv.light_cutoff,
               racks=lv.n_obstacles, peak_bytes=peak_rss_bytes())
    return out


def _run_light(size: int) -> dict | str:
    """``measure_light`` in a child process: its result, or a line saying why there is none.
    A size whose light model alone would not fit the memory available is refused up front."""
    from lightplace_ros.core.footprint import BASE_BYTES, available_memory_bytes, light_model_bytes
    from lightplace_ros.core.light.scenario import load_level
    with level_for(size) as level:
        lv = load_level(level)
        need = BASE_BYTES + light_model_bytes(lv.grid, lv.spacing, lv.light_cutoff)
        if need > available_memory_bytes():
            return (f"refused: the light model needs about {need / 2**30:.1f} GiB, "
                    f"{available_memory_bytes() / 2**30:.1f} GiB available")
        try:
            done = subprocess.run([sys.executable, "-m", "lightplace_ros.bench.scaling", "--light",
                                   level], capture_output=True, text=True, timeout=TIMEOUT_SECONDS)
        except subprocess.TimeoutExpired:
            return f"did not finish within {TIMEOUT_SECONDS} s"
    if done.returncode != 0:
        lines = done.stderr.strip().splitlines() or ["no output"]
        return f"failed: {lines[-1]}"
    return json.loads(done.stdout.strip().splitlines()[-1])


def _error(e: dict) -> str:
    return f"rms {e['rms']:.2f}, max {e['max']:.2f} (mean {e['mean']:.1f})"


def fitted_exponent(n: list[float], cost: list[float]) -> float:
    """k of the least-squares fit log cost = a + k log n (numpy.polyfit on log-log)."""
    return float(np.polyfit(np.log(n), np.log(cost), 1)[0])


def light_rows(size: int, got: dict | str) -> list[BenchRow]:
    name = f"scaling {size}x{size}"
    if isinstance(got, str):
        return [BenchRow(f"{name}: light model and placement", float("nan"), None, got)]
    budget = BUDGETS.get(size, {})
    head = (f"{got['free_cells']} free cells, {got['racks']} racks, {got['lights']} lights, "
            f"cut-off {got['cutoff']} m")
    return [
        BenchRow(f"{name}: predicted map (1 reflection, cold cache)", got["predicted"], None,
                 f"{head}; error vs exact on {min(ERROR_CELLS, got['free_cells'])} cells: "
                 f"{_error(got['predicted_error'])}; scenario {got['scenario']:.1f} s"),
        BenchRow(f"{name}: truth (5 reflections, cold cache)", got["truth"], None,
                 f"error vs exact: {_error(got['truth_error'])}"),
        BenchRow(f"{name}: re-configuration, placement (warm)", got["reconf_brightness"],
                 budget.get("placement"),
                 f"positions only (brightness 1) {got['reconf_positions']:.2f} s; first placement "
                 f"(computes the candidate maps) {got['first_brightness']:.2f} s, positions only "
                 f"(maps cached) {got['first_positions']:.2f} s; the belief's re-configuration "
                 "adds to it"),
        BenchRow(f"{name}: peak memory, light model and placement", got["peak_bytes"],
                 budget.get("memory"), "VmHWM of its process", unit="bytes"),
    ]


#: the columns whose growth with n is fitted: (label, source, key)
GROWTH = (("predicted map", "light", "predicted"), ("truth", "light", "truth"),
          ("re-configuration placement", "light", "reconf_brightness"),
          ("positions-only re-configuration", "light", "reconf_positions"),
          ("first placement", "light", "first_brightness"),
          ("light and placement peak memory", "light", "peak_bytes"),
          ("compute per step", "mission", "step"),
          ("process CPU per step", "mission", "step_cpu"),
          ("mission peak memory", "mission", "peak_bytes"))


def growth_rows(results: dict[int, dict]) -> list[BenchRow]:
    out = []
    for label, source, key in GROWTH:
        pairs = [(r["light"]["free_cells"], r[source][key]) for size, r in sorted(results.items())
                 if isinstance(r.get("light"), dict) and isinstance(r.get(source), dict)
                 and r[source].get(key, 0) > 0]
        sizes = [size for size, r in sorted(results.items())
                 if isinstance(r.get("light"), dict) and isinstance(r.get(source), dict)]
        if len(pairs) < 2:
            out.append(BenchRow(f"scaling: growth of {label} with n", float("nan"), None,
                                "fewer than two sizes ran", unit="exponent"))
            continue
        k = fitted_exponent(*zip(*pairs))
        out.append(BenchRow(f"scaling: growth of {label} with n", k, None,
                            f"least squares of log cost on log free cells, sizes "
                            f"{', '.join(map(str, sizes))}", unit="exponent"))
    return out


def rows(quick: bool) -> list[BenchRow]:
    out, results = [], {}
    steps = QUICK_STEPS if quick else STEPS
    for size in QUICK_SIZES if quick else SIZES:
        light = _run_light(size)
        mission = _run_size(size, steps)
        results[size] = {"light": light, "mission": mission}
        out += light_rows(size, light) + mission_rows(size, mission, BUDGETS.get(size, {}))
    return out + growth_rows(results)


def main() -> None:
    parser = argparse.ArgumentParser(description="one row of the scaling table, as JSON")
    parser.add_argument("--light", action="store_true", help="the light model and the placer only")
    parser.add_argument("level", help="a level name or level file")
    parser.add_argument("steps", type=int, nargs="?", default=STEPS)
    args = parser.parse_args()
    print(json.dumps(measure_light(args.level) if args.light else measure(args.level, args.steps)))


if __name__ == "__main__":
    main()
