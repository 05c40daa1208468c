"""Where the robot is on the grid: the one grid transform, and jumps of the pose.

The grid sits in the pose source's frame (``odom`` for odometry, ``map`` for AMCL or motion
capture): world point p is at ``origin + Rot(yaw) p`` there. ``GridFrame`` turns a pose of
that frame into the grid frame and back. ``JumpDetector`` watches consecutive poses for a
move no robot can drive (a Kobuki driver restart resets odometry to (0, 0); AMCL
relocalises): farther than ``threshold`` and faster than ``max_speed``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from lightplace_ros.core.field.go_to_cell import wrap_angle

#: pose_source -> (topic, what it carries)
SOURCES = {"odom": ("odom", "nav_msgs/Odometry"),
           "amcl_pose": ("amcl_pose", "geometry_msgs/PoseWithCovarianceStamped"),
           "mocap": ("pose", "geometry_msgs/PoseStamped")}


@dataclass(frozen=True)
class GridFrame:
    """The grid's corner at (x, y) of the pose frame, its x axis at ``yaw``."""
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    def to_grid(self, x: float, y: float, yaw: float) -> tuple[float, float, float]:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = x - self.x, y - self.y
        return c * dx + s * dy, -s * dx + c * dy, wrap_angle(yaw - self.yaw)

    def from_grid(self, x: float, y: float) -> tuple[float, float]:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return self.x + c * x - s * y, self.y + s * x + c * y


def yaw_of(qz: float, qw: float) -> float:
    """Heading of a planar quaternion (rotation about z only)."""
    return 2.0 * math.atan2(qz, qw)


class JumpDetector:
    """``update(x, y, t)`` returns the jump's length in metres when the pose moved more than
    ``threshold`` since the last one and faster than ``max_speed`` (m/s), else None."""

    def __init__(self, threshold: float, max_speed: float):
        if not threshold > 0 or not max_speed > 0:
            raise ValueError(f"pose jump threshold and speed must be > 0, got {threshold}, "
                             f"{max_speed}")
        self.threshold, self.max_speed = float(threshold), float(max_speed)
        self.last: tuple[float, float, float] | None = None

    def update(self, x: float, y: float, t: float) -> float | None:
        last, self.last = self.last, (float(x), float(y), float(t))
        if last is None:
            return None
        distance = math.dist(last[:2], (x, y))
        if distance > self.threshold and distance > self.max_speed * max(t - last[2], 0.0):
            return distance
        return None
