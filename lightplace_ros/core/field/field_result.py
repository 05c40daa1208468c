"""The field run's result (``field_result.json``): how closely the light of the final
configuration matches the desired map, measured cell by cell by the final survey, beside what
the mission's final belief expected.

Plain data in, plain JSON data out (no ROS): the survey node gathers the arrays, these
functions do the arithmetic. Maps (``desired``, the belief's, a simulated truth) are in
free-cell order (``World.free_cells``); measurements are per surveyed cell.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from lightplace_ros.core.field.survey import SurveyRoute
from lightplace_ros.core.light.world import World


def survey_summary(measured, desired, belief_mean, belief_std, truth=None) -> dict:
    """Error statistics over the surveyed cells (arrays aligned cell by cell). The error is
    measured - desired; ``predicted_rmse`` is the RMSE the belief expects over the same cells,
    sqrt(mean((belief_mean - desired)^2 + belief_std^2)); with a simulated ``truth``,
    ``simulated_true_rmse`` is the true light's RMSE against the desired map there. With no
    cell every statistic is None."""
    measured, desired = np.asarray(measured, float), np.asarray(desired, float)
    belief_mean, belief_std = np.asarray(belief_mean, float), np.asarray(belief_std, float)
    error = np.abs(measured - desired)
    empty = error.size == 0
    summary = {
        "n_cells": int(error.size),
        "rmse": None if empty else float(np.sqrt(np.mean(error ** 2))),
        "median_abs_error": None if empty else float(np.median(error)),
        "upper_quartile_abs_error": None if empty else float(np.percentile(error, 75)),
        "max_abs_error": None if empty else float(np.max(error)),
        "predicted_rmse": None if empty else float(np.sqrt(np.mean(
            (belief_mean - desired) ** 2 + belief_std ** 2)))}
    if truth is not None:
        summary["simulated_true_rmse"] = None if empty else float(np.sqrt(np.mean(
            (np.asarray(truth, float) - desired) ** 2)))
    return summary


def field_result(world: World, *, desired, belief_mean, belief_std, cells: Sequence[int],
                 measured, measured_variance, unreached: Sequence[tuple[int, str]],
                 route: SurveyRoute | None, seconds: float, configuration: dict,
                 config_id: int, settings: dict, truth=None, retried: int = 0) -> dict:
    """The result of a field run. ``cells``: the surveyed cells in the order measured, with
    ``measured``/``measured_variance`` aligned; ``unreached``: (cell, reason) of each stop not
    measured (the cells a survey at scale left out are ``route.skipped``); ``retried``: how many
    stops were tried a second time; ``route``: None for a run without survey (``survey: false``,
    no cells);
    ``seconds``: the survey's duration; ``truth``: the simulated true light (a rehearsal)."""
    index = world.free_index[np.asarray(cells, dtype=int)]
    maps = {"desired": desired, "belief_mean": belief_mean, "belief_std": belief_std}
    if truth is not None:
        maps["true"] = truth
    at = {name: np.asarray(values, float)[index] for name, values in maps.items()}
    measured = np.asarray(measured, float)
    rows = []
    for k, cell in enumerate(cells):
        x, y = world.cell_centres[cell]
        row = {"cell": int(cell), "x": float(x), "y": float(y),
               "desired": float(at["desired"][k]), "measured": float(measured[k]),
               "measured_std": float(np.sqrt(measured_variance[k])),
               "belief_mean": float(at["belief_mean"][k]),
               "belief_std": float(at["belief_std"][k]),
               "error": float(measured[k] - at["desired"][k])}
        if truth is not None:
            row["true"] = float(at["true"][k])
        rows.append(row)
    stops = 0 if route is None else len(route.stops)
    return {
        "survey": route is not None,
        "cells": rows,
        "unreached": [{"cell": int(cell), "reason": str(reason)} for cell, reason in unreached],
        "skipped": [] if route is None else [int(c) for c in route.skipped],
        "retried": int(retried),
        "summary": survey_summary(measured, at["desired"], at["belief_mean"], at["belief_std"],
                                  at.get("true")),
        "route": None if route is None else {
            "start_cell": route.start_cell, "stops": stops, "moves": route.moves,
            "length_m": route.length_m, "cells": list(route.stops),
            "budget": route.budget, "stride": route.stride},
        "timing": {"seconds": float(seconds),
                   "seconds_per_stop": float(seconds) / stops if stops else None},
        "configuration": configuration,
        "config_id": int(config_id),
        "settings": settings,
    }


def summary_line(result: dict) -> str:
    """One log line saying how the run was judged."""
    if not result["survey"]:
        return (f"no survey (survey: false): configuration {result['config_id']} kept, "
                f"nothing measured")
    s, route = result["summary"], result["route"]
    line = (f"survey of configuration {result['config_id']}: {s['n_cells']} of "
            f"{route['stops']} cells measured ({len(result['unreached'])} unreached, "
            f"{result['retried']} tried again"
            + (f", {len(result['skipped'])} skipped" if result.get("skipped") else "")
            + "), route "
            f"{route['moves']} moves {route['length_m']:.1f} m in "
            f"{result['timing']['seconds']:.0f} s")
    if not s["n_cells"]:
        return line
    line += (f"; RMSE {s['rmse']:.3g} (belief predicted {s['predicted_rmse']:.3g}), "
             f"|error| median {s['median_abs_error']:.3g}, upper quartile "
             f"{s['upper_quartile_abs_error']:.3g}, max {s['max_abs_error']:.3g}")
    if s.get("simulated_true_rmse") is not None:
        line += f"; simulated true RMSE {s['simulated_true_rmse']:.3g}"
    return line
