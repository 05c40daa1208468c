"""What the Kobuki stand-in needs to bump into boxes (pure): the round base against
axis-aligned boxes, and which of its three bumpers a contact presses.

The Kobuki is a disc of ``RADIUS`` with bumpers on the left, centre and right of its front;
a contact within ``CENTRE_HALF_ANGLE`` of the heading presses the centre one.
"""
from __future__ import annotations

import math
from typing import Sequence

from lightplace_ros.core.field.go_to_cell import wrap_angle

RADIUS = 0.177                      # m
CENTRE_HALF_ANGLE = math.radians(20.0)
LEFT, CENTRE, RIGHT = 0, 1, 2       # BumperEvent.LEFT, CENTER, RIGHT

Box = tuple[float, float, float, float]     # x_min, y_min, x_max, y_max


def boxes_from_flat(values: Sequence[float]) -> list[Box]:
    """``[x_min, y_min, x_max, y_max, ...]`` (a ROS parameter is a flat list) as boxes."""
    if len(values) % 4:
        raise ValueError(f"boxes needs 4 numbers a box (x_min, y_min, x_max, y_max), got "
                         f"{len(values)}")
    boxes = [tuple(float(v) for v in values[i:i + 4]) for i in range(0, len(values), 4)]
    for box in boxes:
        if not (box[0] < box[2] and box[1] < box[3]):
            raise ValueError(f"box {list(box)} needs x_min < x_max and y_min < y_max")
    return boxes


def nearest_contact(x: float, y: float, boxes: Sequence[Box]) -> tuple[float, float, float]:
    """(distance, px, py): the nearest box point to (x, y) and how far it is (inf: no box)."""
    best = (math.inf, x, y)
    for x0, y0, x1, y1 in boxes:
        px, py = min(max(x, x0), x1), min(max(y, y0), y1)
        best = min(best, (math.hypot(px - x, py - y), px, py))
    return best


def pressed_bumper(x: float, y: float, yaw: float, boxes: Sequence[Box]) -> int | None:
    """The bumper a box touching the disc at (x, y) presses, None when none touches or the
    contact is behind the bumpers (more than 90 degrees off the heading)."""
    distance, px, py = nearest_contact(x, y, boxes)
    if distance > RADIUS:
        return None
    bearing = wrap_angle(math.atan2(py - y, px - x) - yaw) if distance > 0 else 0.0
    if abs(bearing) > math.pi / 2:
        return None
    if abs(bearing) <= CENTRE_HALF_ANGLE:
        return CENTRE
    return LEFT if bearing > 0 else RIGHT
