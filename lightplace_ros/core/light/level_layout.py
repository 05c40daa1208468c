"""Explicit layouts in level files: measured obstacles and lights instead of seeded ones.

The field system runs in a real room, so a level file may list the boxes, target lights and
unknown lights measured there (params/levels/README.md); ``make_scenario`` uses a list instead
of the seeded draw of that part. This module reads the entries and checks them against the
workspace and the obstacles, with messages that name the entry.
"""
from __future__ import annotations

import math
from numbers import Real

import numpy as np

from lightplace_ros.core.light.world import Box, Circle, Obstacle, World

#: each explicit list: its count field and the shape of one entry (for messages)
LISTS = {
    "obstacles": ("n_obstacles", "{box: [cx, cy, width, height]} or {circle: [cx, cy, radius]}"),
    "target_lights": ("n_target_lights", "[x, y]"),
    "unknown_lights": ("n_unknown_lights", "[x, y] or [x, y, brightness]"),
}
_SIZES = {"box": (4,), "circle": (3,), "target_lights": (2,), "unknown_lights": (2, 3)}


class LayoutError(ValueError):
    """An explicit obstacle or light entry that cannot be used (the message names it)."""


def _is_number(value) -> bool:
    return isinstance(value, Real) and not isinstance(value, bool) and math.isfinite(value)


def _numbers(what: str, value, sizes: tuple[int, ...], shape: str) -> tuple[float, ...]:
    if not (isinstance(value, (list, tuple)) and len(value) in sizes and all(map(_is_number, value))):
        raise LayoutError(f"{what}: expected {shape} (numbers, metres)")
    return tuple(float(v) for v in value)


def _obstacle(what: str, entry, reflectivity: float) -> Obstacle:
    """A Box or Circle from ``{box: [cx, cy, w, h]}`` / ``{circle: [cx, cy, r]}``."""
    if isinstance(entry, (Box, Circle)):
        return entry
    shape = LISTS["obstacles"][1]
    kinds = set(entry) & {"box", "circle"} if isinstance(entry, dict) else set()
    if len(kinds) != 1 or set(entry) - kinds - {"reflectivity"}:
        raise LayoutError(f"{what}: expected {shape}, optionally with reflectivity")
    kind = kinds.pop()
    values = _numbers(what, entry[kind], _SIZES[kind], shape)
    reflectivity = entry.get("reflectivity", reflectivity)
    if not (_is_number(reflectivity) and 0.0 <= reflectivity <= 1.0):
        raise LayoutError(f"{what}: reflectivity must be a number in [0, 1], got {reflectivity!r}")
    if not all(v > 0 for v in values[2:]):
        raise LayoutError(f"{what}: {'width and height' if kind == 'box' else 'radius'} must be positive")
    if kind == "box":
        cx, cy, width, height = values
        return Box(cx, cy, width / 2.0, height / 2.0, float(reflectivity))
    return Circle(*values, float(reflectivity))


def check_is_list(key: str, entries) -> None:
    """Raise LayoutError unless the explicit list ``key`` is a list (or tuple)."""
    if not isinstance(entries, (list, tuple)):
        raise LayoutError(f"{key} must be a list of {LISTS[key][1]}, got {entries!r}")


def _entry(key: str, what: str, entry, level, workspace: World):
    """One entry of list ``key`` read and checked against the workspace."""
    x0, y0, x1, y1 = workspace.bounds
    inside = f"the workspace [{x0:g}, {x1:g}] x [{y0:g}, {y1:g}]"
    if key == "obstacles":
        item = _obstacle(what, entry, level.reflectivity)
        hx, hy = (item.half_w, item.half_h) if isinstance(item, Box) else (item.radius, item.radius)
        if not (x0 <= item.cx - hx and item.cx + hx <= x1 and y0 <= item.cy - hy and item.cy + hy <= y1):
            raise LayoutError(f"{what}: not inside {inside}")
        return item
    item = _numbers(what, entry, _SIZES[key], LISTS[key][1])
    if len(item) == 3 and not 0.0 <= item[2] <= 1.0:
        raise LayoutError(f"{what}: brightness must be in [0, 1]")
    if not workspace.in_workspace(np.array(item[:2])):
        raise LayoutError(f"{what}: outside {inside}")
    if key == "unknown_lights" and len(item) == 2:
        item = (*item, float(level.unknown_brightness))
    return item


def check_lights_clear(key: str, lights, obstacles, obstacle_label: str) -> None:
    """Raise LayoutError for the first light of ``key`` inside (or on) one of ``obstacles``."""
    if not len(lights) or not len(obstacles):
        return
    points = np.array([light[:2] for light in lights], dtype=float)
    # every obstacle against every light at once (a 400x400 hall: 700 lights, 400 racks)
    inside = np.stack([obstacle.sdf(points) <= 0.0 for obstacle in obstacles], axis=1)
    hit = np.flatnonzero(inside.any(axis=1))
    if hit.size:
        i = int(hit[0])
        j = int(np.argmax(inside[i]))
        raise LayoutError(f"{key} entry {i + 1} {list(lights[i][:2])}: inside {obstacle_label} {j + 1}")


def explicit_layout(level) -> dict[str, tuple | None]:
    """The explicit lists of ``level`` (a TaskLevel) read and checked.

    Obstacles become Box/Circle (reflectivity defaults to the level's), target lights (x, y),
    unknown lights (x, y, brightness) with brightness defaulting to ``unknown_brightness``;
    None for a list the level does not give. Every list must match its count, lie in the
    workspace, and no light may be inside a listed obstacle.
    """
    workspace = World(nx=level.grid[0], ny=level.grid[1], spacing=level.spacing)
    layout = {}
    for key, (count, _) in LISTS.items():
        entries = getattr(level, key)
        if entries is None:
            layout[key] = None
            continue
        check_is_list(key, entries)
        if len(entries) != getattr(level, count):
            raise LayoutError(f"{count} is {getattr(level, count)} but {key} has {len(entries)}; "
                              f"give equal values or leave {count} out")
        layout[key] = tuple(_entry(key, f"{key} entry {i} {entry!r}", entry, level, workspace)
                            for i, entry in enumerate(entries, 1))
    if layout["obstacles"] is not None:
        for key in ("target_lights", "unknown_lights"):
            check_lights_clear(key, layout[key] or (), layout["obstacles"], "obstacles entry")
    return layout
