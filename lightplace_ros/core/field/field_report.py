"""Field runs side by side (``lightplace field-report``): which run matched the desired light
better, and whether the runs may be compared at all.

Two parts, both plain data (no ROS, no matplotlib):

- what the survey node adds to ``field_result.json`` so that a run says what it was
  (:func:`room_facts`, :func:`run_timing`): the system, the room (level) with its grid, boxes,
  desired map and target lights, in a rehearsal the simulated unknown lights, the operator's
  time per placement and the run's time;
- reading run folders back (:func:`load_field_runs`), refusing runs that are not comparable
  (another desired map, other boxes or another grid: :class:`IncomparableRuns`), and the table
  (:func:`field_table`, :func:`table_markdown`). The figure and the files are
  ``lightplace_ros.field_report.write_field_report``.

A result written before these facts existed is read with its room rebuilt from its settings
(level, env seed, seed, regime), when its level file can still be found.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lightplace_ros.core.light.world import Box, Circle, World

RESULT_FILE = "field_result.json"
OPTIONS_FILE = "run.yaml"
#: how far two runs' numbers (box corners, desired light) may differ and still be the same room
TOLERANCE = 1e-6


class FieldReportError(ValueError):
    """A run folder that cannot be read as a finished field run (the message names it)."""


class IncomparableRuns(FieldReportError):
    """Two runs of different rooms: another desired map, other boxes or another grid (the
    message names the difference and both folders)."""


# --- what a result says about its run (written by the survey node) -------------------------
def world_dict(world: World) -> dict:
    """The grid and the boxes of ``world`` as plain data (the level file's obstacle style)."""
    obstacles = []
    for o in world.obstacles:
        if isinstance(o, Box):
            obstacles.append({"box": [o.cx, o.cy, 2 * o.half_w, 2 * o.half_h],
                              "reflectivity": o.reflectivity})
        else:
            obstacles.append({"circle": [o.cx, o.cy, o.radius], "reflectivity": o.reflectivity})
    return {"grid": [int(world.nx), int(world.ny)], "spacing": float(world.spacing),
            "origin": [float(v) for v in world.origin], "obstacles": obstacles}


def world_from_dict(data: dict) -> World:
    """The World ``world_dict`` wrote."""
    obstacles = []
    for o in data.get("obstacles", []):
        if "box" in o:
            cx, cy, w, h = o["box"]
            obstacles.append(Box(cx, cy, w / 2, h / 2, o.get("reflectivity", 0.35)))
        else:
            cx, cy, r = o["circle"]
            obstacles.append(Circle(cx, cy, r, o.get("reflectivity", 0.35)))
    nx, ny = data["grid"]
    return World(nx=int(nx), ny=int(ny), spacing=float(data["spacing"]),
                 origin=tuple(data.get("origin", (0.0, 0.0))), obstacles=tuple(obstacles))


def room_facts(scenario, rehearsal: bool) -> dict:
    """The room of a run: its level (name and file), grid and boxes, the target lights and the
    desired map (free-cell order), and in a rehearsal the simulated unknown lights (a real run
    measures the real ones: None)."""
    unknown = None
    if rehearsal:
        unknown = {"positions": scenario.unknown_lights.positions.tolist(),
                   "brightness": scenario.unknown_lights.brightness.tolist()}
    return {"level": {"name": scenario.level.name, "file": scenario.level.source},
            "world": world_dict(scenario.world),
            "target_lights": scenario.target_lights.positions.tolist(),
            "desired_map": [float(v) for v in scenario.desired],
            "unknown_lights": unknown}


def run_timing(placements: dict[int, tuple[float, float]], run_start: float | None,
               mission_end: float | None, last_measured: float | None) -> dict:
    """The run's times (s, on the run's clock): ``placements`` maps a configuration to
    (asked, answered): the request's stamp and the stamp of the step report made once it was
    applied (configuration 0's includes the belief's first update, well under a second);
    ``operator_seconds`` is their sum, ``mission_seconds`` step 0 to the survey's start,
    ``run_seconds`` step 0 to the last survey measurement (a stopped and resumed run counts
    the time it was stopped)."""
    per = [{"config_id": int(c), "seconds": max(0.0, float(b - a))}
           for c, (a, b) in sorted(placements.items())]
    span = (lambda a, b: None if a is None or b is None else max(0.0, float(b - a)))
    return {"placements": per,
            "operator_seconds": float(sum(p["seconds"] for p in per)) if per else None,
            "mission_seconds": span(run_start, mission_end),
            "run_seconds": span(run_start, last_measured if last_measured is not None
                                else mission_end)}


# --- reading runs back ----------------------------------------------------------------------
@dataclass(frozen=True)
class FieldRun:
    """One finished field run read from its folder (``result`` is its field_result.json)."""

    folder: Path
    result: dict
    options: dict
    system: str
    level: str
    world: World
    desired: np.ndarray        # the desired map over the free cells
    target_lights: np.ndarray  # (n, 2)
    unknown_lights: np.ndarray | None   # (n, 2), a rehearsal's simulated ones; else None

    @property
    def rehearsal(self) -> bool:
        return bool(self.options.get("rehearsal", self.result.get("unknown_lights") is not None))

    @property
    def cells(self) -> list[dict]:
        return self.result.get("cells", [])

    @property
    def abs_errors(self) -> np.ndarray:
        """|measured - desired| per surveyed cell, in the order measured."""
        return np.array([abs(c["measured"] - c["desired"]) for c in self.cells], dtype=float)

    @property
    def label(self) -> str:
        return f"{self.system}, {self.level}" + (" (rehearsal)" if self.rehearsal else "")


def _read_options(folder: Path) -> dict:
    path = folder / OPTIONS_FILE
    if not path.is_file():
        return {}
    import yaml
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError):
        return {}
    return data if isinstance(data, dict) else {}


def _system_name(result: dict, options: dict) -> str:
    from lightplace_ros.core.settings import system_of
    settings = result.get("settings") or {}
    named = result.get("system") or options.get("system") or system_of(settings)
    if named:
        return str(named)
    parts = [str(settings.get(k, "?")) for k in ("model", "trigger", "trigger_param", "placer")]
    return "custom (" + " ".join(parts) + ")"


def _room_from_settings(folder: Path, settings: dict) -> dict:
    """room_facts for a result written before it carried them, from its settings."""
    from lightplace_ros.core.light.scenario import ScenarioError, make_scenario
    level = settings.get("level")
    if level is None:
        raise FieldReportError(f"{folder / RESULT_FILE}: no room and no settings to rebuild it")
    if isinstance(level, str) and not Path(level).is_absolute() and (folder / level).is_file():
        level = str(folder / level)
    try:
        scenario = make_scenario(level, int(settings.get("env_seed", 1)),
                                 int(settings.get("seed", 0)), settings.get("regime", "default"))
    except ScenarioError as exc:
        raise FieldReportError(f"{folder / RESULT_FILE}: the result names no room and its "
                               f"level cannot be rebuilt ({exc})") from None
    facts = room_facts(scenario, rehearsal=False)
    return facts


def load_field_run(folder: str | Path) -> FieldRun:
    """The finished run in ``folder`` (FieldReportError: no folder, no field_result.json, not
    a result)."""
    folder = Path(folder).expanduser()
    if not folder.is_dir():
        raise FieldReportError(f"{folder}: no such run folder")
    path = folder / RESULT_FILE
    if not path.is_file():
        raise FieldReportError(f"{folder}: no {RESULT_FILE} (the run has not finished its "
                               f"survey; resume it, or leave it out)")
    try:
        result = json.loads(path.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise FieldReportError(f"{path}: not a field result ({exc})") from None
    if not isinstance(result, dict) or not isinstance(result.get("cells"), list):
        raise FieldReportError(f"{path}: not a field result (no cells)")
    options = _read_options(folder)
    facts = result if "world" in result else {**_room_from_settings(folder, result.get(
        "settings") or {}), **{k: result[k] for k in ("unknown_lights",) if k in result}}
    try:
        world = world_from_dict(facts["world"])
        desired = np.asarray(facts["desired_map"], dtype=float)
        targets = np.asarray(facts.get("target_lights", []), dtype=float).reshape(-1, 2)
    except (KeyError, TypeError, ValueError) as exc:
        raise FieldReportError(f"{path}: its room cannot be read ({exc})") from None
    if desired.size != world.free_cells.size:
        raise FieldReportError(f"{path}: its desired map has {desired.size} cells, its grid "
                               f"{world.free_cells.size} free cells")
    unknown = facts.get("unknown_lights")
    unknown = None if unknown is None else np.asarray(unknown.get("positions", []),
                                                      dtype=float).reshape(-1, 2)
    level = (facts.get("level") or {}).get("name") or str((result.get("settings") or {}).get(
        "level", "?"))
    return FieldRun(folder, result, options, _system_name(result, options), level, world,
                    desired, targets, unknown)


def comparison(a: FieldRun, b: FieldRun) -> str | None:
    """How the rooms of ``a`` and ``b`` differ (grid, boxes, desired map), or None."""
    wa, wb = world_dict(a.world), world_dict(b.world)
    if (wa["grid"], wa["spacing"], wa["origin"]) != (wb["grid"], wb["spacing"], wb["origin"]):
        return (f"a different grid ({wa['grid'][0]}x{wa['grid'][1]} at {wa['spacing']:g} m vs "
                f"{wb['grid'][0]}x{wb['grid'][1]} at {wb['spacing']:g} m)")

    def corners(world):
        return sorted(tuple(round(v, 6) for v in (o.get("box") or o.get("circle")))
                      for o in world_dict(world)["obstacles"])
    ca, cb = corners(a.world), corners(b.world)
    if len(ca) != len(cb) or any(not np.allclose(p, q, atol=TOLERANCE) if len(p) == len(q)
                                 else True for p, q in zip(ca, cb)):
        return f"other boxes ({len(ca)} vs {len(cb)} boxes, not at the same places)"
    if a.desired.shape != b.desired.shape or not np.allclose(a.desired, b.desired,
                                                             atol=TOLERANCE, rtol=0):
        worst = (float(np.max(np.abs(a.desired - b.desired)))
                 if a.desired.shape == b.desired.shape else math.inf)
        return f"a different desired map (up to {worst:.3g} apart)"
    return None


def load_field_runs(folders) -> list[FieldRun]:
    """The finished runs of ``folders``, in that order, checked to be comparable: the same
    grid, boxes and desired map (the systems, the unknown and configured lights may differ).
    FieldReportError for a folder that is no finished run, IncomparableRuns (a FieldReportError,
    so a ValueError) naming the difference and the two folders."""
    folders = list(folders)
    if not folders:
        raise FieldReportError("no run folder given")
    runs = [load_field_run(folder) for folder in folders]
    for run in runs[1:]:
        why = comparison(runs[0], run)
        if why:
            raise IncomparableRuns(f"{run.folder} and {runs[0].folder} are not comparable: "
                                   f"{why}")
    return runs


# --- the table ------------------------------------------------------------------------------
def _stat(errors: np.ndarray, what: str) -> float | None:
    if errors.size == 0:
        return None
    return float({"rmse": lambda e: np.sqrt(np.mean(e ** 2)), "median": np.median,
                  "upper_quartile": lambda e: np.percentile(e, 75), "max": np.max}[what](errors))


def field_table(runs: list[FieldRun]) -> list[dict]:
    """One row per run: folder, system, level (room), rehearsal, RMSE, median, upper
    quartile and max of |measured - desired| over the surveyed cells (computed from the cells),
    cells measured, cells not reached, re-configurations (configurations after the initial one),
    operator seconds (placing the lights, all placements) and run seconds (step 0 to the last
    survey measurement); None where a result does not say."""
    rows = []
    for run in runs:
        errors = run.abs_errors
        timing = run.result.get("timing") or {}
        rows.append({
            "folder": str(run.folder), "system": run.system, "level": run.level,
            "rehearsal": run.rehearsal,
            "rmse": _stat(errors, "rmse"), "median_abs_error": _stat(errors, "median"),
            "upper_quartile_abs_error": _stat(errors, "upper_quartile"),
            "max_abs_error": _stat(errors, "max"),
            "cells_measured": int(errors.size),
            "cells_unreached": len(run.result.get("unreached") or []),
            "replacements": int(run.result.get("config_id", 0)),
            "operator_seconds": timing.get("operator_seconds"),
            "run_seconds": timing.get("run_seconds"),
        })
    return rows


COLUMNS = (("folder", "run folder"), ("system", "system"), ("level", "room"),
           ("rmse", "RMSE"), ("median_abs_error", "median"),
           ("upper_quartile_abs_error", "upper quartile"), ("max_abs_error", "max"),
           ("cells_measured", "cells measured"), ("replacements", "re-configurations"),
           ("operator_seconds", "operator time"), ("run_seconds", "run time"))


def duration(seconds: float | None) -> str:
    """``1 h 02 min``, ``4 min 05 s``, ``12.3 s``; '-' for None."""
    if seconds is None:
        return "-"
    seconds = float(seconds)
    if seconds < 60:
        return f"{seconds:.1f} s"
    minutes, rest = divmod(int(round(seconds)), 60)
    if minutes < 60:
        return f"{minutes} min {rest:02d} s"
    return f"{minutes // 60} h {minutes % 60:02d} min"


def _cell(key: str, value) -> str:
    if value is None:
        return "-"
    if key in ("operator_seconds", "run_seconds"):
        return duration(value)
    if key == "folder":
        return f"`{Path(value).name}`"
    if isinstance(value, float):
        return f"{value:.2f}"
    return str(value)


def cells_note(runs: list[FieldRun]) -> str:
    """A sentence when the runs measured different cells (unreached or skipped ones differ),
    else ''."""
    sets = [{c["cell"] for c in run.cells} for run in runs]
    if not sets or all(cells == sets[0] for cells in sets):
        return ""
    common = set.intersection(*sets)
    return (f"The runs measured different cells ({len(common)} cells in all of them, "
            f"{len(set.union(*sets))} in any): their errors are over different cells.")


def table_markdown(rows: list[dict], title: str = "Field runs", note: str = "") -> str:
    """The table as Markdown, with the error unit and what each time is (and ``note``)."""
    lines = [f"# {title}", "",
             "|" + "|".join(label for _, label in COLUMNS) + "|",
             "|" + "|".join("---" for _ in COLUMNS) + "|"]
    lines += ["|" + "|".join(_cell(key, row[key]) for key, _ in COLUMNS) + "|" for row in rows]
    lines += ["", "Errors: |measured - desired| over the surveyed cells (model units); RMSE, "
              "median, upper quartile and max of it per run. Re-configurations: "
              "configurations after the initial one. Operator time: placing the lights, all "
              "placements; run time: step 0 to the last survey measurement (on the run's clock: "
              "a rehearsal's stand-ins run --time-scale times faster)."] + ([note] if note else [])
    for row in rows:
        lines.append(f"- `{Path(row['folder']).name}`: {row['folder']}")
    return "\n".join(lines) + "\n"
