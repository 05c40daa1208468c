"""Realistic warehouse levels at any grid size: the rule behind ``params/levels/warehouse57.yaml``
and ``warehouse100.yaml`` (issue 34), and the levels ``lightplace bench``'s scaling rows run on.

A real hall is not a larger room of the paper's clutter (``scaled_level``, ``warehouse40``): its
high-bay lights stand metres apart whatever the hall's size, its racks are long rows with aisles
between them, and a few bright unknown sources (windows, skylights, an open door) add light.
The rule, for an ``s`` x ``s`` grid of 0.35 m cells (side ``W = 0.35 s`` m):

* racks: boxes ``RACK_DEPTH`` (1.05 m, 3 cells) deep, in columns along y at a pitch of
  ``RACK_DEPTH + AISLE`` (2.8 m aisles), inside a perimeter aisle of ``PERIMETER`` (2.1 m) along
  every wall; each column is cut by cross aisles of ``CROSS_AISLE`` (2.1 m) into the fewest equal
  runs no longer than ``MAX_RUN`` (10.5 m); rack edges on the cell lattice;
* target lights (the lit design, brightness 1): a k x k grid, ``k = max(1, round(W /
  LIGHT_PITCH))`` with ``LIGHT_PITCH`` 5 m, at the centres of a k x k split of the hall, each
  moved along x to the centre of its nearest aisle when it would fall on or beside a rack;
* configured lights: as many as target lights (the robot places the hall's lights);
* unknown lights: ``max(2, round(4 W / WINDOW_PITCH))`` (one per 20 m of wall), seeded, at
  ``UNKNOWN_BRIGHTNESS`` 0.5 (a window is half a lamp at the sensor);
* light model cut-off ``CUTOFF`` = sqrt(P b / sigma) = 10 m: where one full-brightness light
  (P = 100, b = 1) falls to the sensor noise (sigma = 1); see ``lighting.LightModel``.

``python -m lightplace_ros.core.light.warehouse SIDE`` prints the level file of a side (the
two files in params/levels were written by it; a test keeps them equal).
"""
from __future__ import annotations

import math
import sys

import yaml

from lightplace_ros.core.light.scenario import TaskLevel

SPACING = 0.35
RACK_DEPTH = 1.05
AISLE = 2.8
PERIMETER = 2.1
CROSS_AISLE = 2.1
MAX_RUN = 10.5
LIGHT_PITCH = 5.0
WINDOW_PITCH = 20.0
UNKNOWN_BRIGHTNESS = 0.5
CUTOFF = 10.0
#: a target light keeps this clearance (m) from every rack
LIGHT_CLEARANCE = 0.35


def racks(side: int) -> list[tuple[float, float, float, float]]:
    """The racks of an ``side`` x ``side`` hall as (cx, cy, width, height) in metres."""
    width = side * SPACING
    inner = width - 2 * PERIMETER
    if inner < RACK_DEPTH:
        return []
    pitch = RACK_DEPTH + AISLE
    n_columns = int((inner + AISLE) // pitch + 1e-9)
    n_runs = max(1, math.ceil((inner + CROSS_AISLE) / (MAX_RUN + CROSS_AISLE) - 1e-9))
    run = (inner - (n_runs - 1) * CROSS_AISLE) / n_runs
    run = math.floor(run / SPACING + 1e-9) * SPACING      # rack ends on the cell lattice
    used = n_columns * pitch - AISLE
    x_start = PERIMETER + round((inner - used) / 2 / SPACING) * SPACING
    out = []
    for c in range(n_columns):
        cx = x_start + c * pitch + RACK_DEPTH / 2
        for r in range(n_runs):
            cy = PERIMETER + r * (run + CROSS_AISLE) + run / 2
            out.append((round(cx, 6), round(cy, 6), RACK_DEPTH, round(run, 6)))
    return out


def target_lights(side: int) -> list[tuple[float, float]]:
    """The k x k high-bay grid of the hall, moved off the racks (see the module doc)."""
    width = side * SPACING
    k = max(1, round(width / LIGHT_PITCH))
    boxes = racks(side)
    columns = sorted({b[0] for b in boxes})
    aisles = ([columns[0] - (RACK_DEPTH + AISLE) / 2] if columns else []) + \
        [x + (RACK_DEPTH + AISLE) / 2 for x in columns]
    out = []
    for j in range(k):
        for i in range(k):
            x, y = (i + 0.5) * width / k, (j + 0.5) * width / k
            near = [b for b in boxes if abs(x - b[0]) < b[2] / 2 + LIGHT_CLEARANCE
                    and abs(y - b[1]) < b[3] / 2 + LIGHT_CLEARANCE]
            if near and aisles:
                x = min(aisles, key=lambda a: (abs(a - x), a))
            out.append((round(x, 6), round(y, 6)))
    return out


def n_unknown(side: int) -> int:
    return max(2, round(4 * side * SPACING / WINDOW_PITCH))


def level_data(side: int) -> dict:
    """The level file's fields for a ``side`` x ``side`` hall."""
    lights = target_lights(side)
    return {
        "name": f"warehouse{side}",
        "grid": [side, side],
        "spacing": SPACING,
        "n_unknown_lights": n_unknown(side),
        "n_configured_lights": len(lights),
        "unknown_brightness": UNKNOWN_BRIGHTNESS,
        "reflectivity": 0.35,
        "light_cutoff": CUTOFF,
        "obstacles": [{"box": list(b)} for b in racks(side)],
        "target_lights": [list(p) for p in lights],
    }


def warehouse_level(side: int) -> TaskLevel:
    """The ``TaskLevel`` of ``level_data(side)``."""
    data = level_data(side)
    return TaskLevel(**{**data, "grid": tuple(data["grid"]), "n_obstacles": len(data["obstacles"]),
                        "n_target_lights": len(data["target_lights"])})


def level_text(side: int) -> str:
    """The level file of a side: the rule as a comment, then the fields."""
    data = level_data(side)
    width = side * SPACING
    head = (f"# Realistic warehouse: {side}x{side} cells of {SPACING} m ({width:.2f} m square), issue 34.\n"
            "# Written by `python -m lightplace_ros.core.light.warehouse "
            f"{side}` (core/light/warehouse.py; a test keeps it equal).\n"
            "# Scaling rule (a real hall, not level A's clutter per area): racks 1.05 m deep in columns\n"
            "# along y, 2.8 m aisles, a 2.1 m perimeter aisle, runs of at most 10.5 m cut by 2.1 m cross\n"
            "# aisles; high-bay target lights on a k x k grid 5 m apart (k = round(side / 5 m)), moved\n"
            "# into the nearest aisle when on a rack; as many configured lights as target lights; one\n"
            "# bright unknown source (window, door) per 20 m of wall, seeded, brightness 0.5; light\n"
            "# cut-off 10 m, where a full-brightness light falls to the sensor noise (sqrt(P / sigma)).\n"
            f"# Counts here: {len(data['obstacles'])} racks, {len(data['target_lights'])} target and "
            f"configured lights, {data['n_unknown_lights']} unknown sources.\n")
    return head + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)


if __name__ == "__main__":
    sys.stdout.write(level_text(int(sys.argv[1])))
