"""Where the robot is on the grid: the one grid transform, and jumps of the pose.

The grid sits in the pose source's frame (``odom`` for odometry, ``map`` for AMCL or motion
capture): world point p is at ``origin + Rot(yaw) p`` there. ``GridFrame`` turns a pose of
that frame into the grid frame and back. ``JumpDetector`` watches consecutive poses for a
move no robot can drive (a Kobuki driver restart resets odometry to (0, 0); AMCL
relocalises): farther than ``threshold`` and faster than ``max_speed``. ``PoseWait`` decides
what a goal does while no pose comes (a driver restart, a USB hiccup, a starved CPU): the
robot stops, the goal waits for the pose to come back, and only a long silence fails it.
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


DRIVE, WAIT, LOST = "drive", "wait", "lost"


class PoseWait:
    """One goal's patience with the pose stream. A pose older than ``stale_after`` seconds
    stops the robot; the goal then waits until one comes again, for ``wait`` seconds counted
    from the last pose (or from ``start``, the goal's start, when none came since).

    ``update(now, pose_time)`` (``pose_time``: when the last pose came, None: never) returns
    (state, seconds): (DRIVE, the seconds the goal had been waiting, 0 when it was not: the
    controller's clocks are moved on by that much), (WAIT, the seconds without a pose) or
    (LOST, the seconds without a pose, more than ``wait``: the goal fails)."""

    def __init__(self, stale_after: float, wait: float, start: float):
        if not stale_after > 0 or not wait >= 0:
            raise ValueError(f"odom_timeout must be > 0 and pose_wait >= 0, got {stale_after}, "
                             f"{wait}")
        self.stale_after, self.wait, self.start = float(stale_after), float(wait), float(start)
        self.since: float | None = None      # when the robot was stopped for want of a pose

    def update(self, now: float, pose_time: float | None) -> tuple[str, float]:
        if pose_time is not None and now - pose_time <= self.stale_after:
            waited, self.since = (0.0 if self.since is None else now - self.since), None
            return DRIVE, waited
        if self.since is None:
            self.since = now
        silent = now - (self.start if pose_time is None else max(pose_time, self.start))
        return (LOST if silent > self.wait else WAIT), silent


def compose(a: tuple[float, float, float], b: tuple[float, float, float]
            ) -> tuple[float, float, float]:
    """The planar pose ``b`` (x, y, yaw) given in frame ``a``, expressed where ``a`` is."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], wrap_angle(a[2] + b[2])


def inverse(a: tuple[float, float, float]) -> tuple[float, float, float]:
    """The planar transform undoing ``a``: ``compose(a, inverse(a))`` is the identity."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return -c * a[0] - s * a[1], s * a[0] - c * a[1], wrap_angle(-a[2])


class OdometryCorrection:
    """A map pose at odometry's rate, from a localiser that publishes seldom (AMCL updates
    ``amcl_pose`` only after the robot moved or turned some way, a few times a minute at rest,
    so on its own it is stale within a second). As AMCL's own map -> odom transform: each map
    pose fixes the correction ``map_pose o odom_pose^-1`` with the odometry of that moment,
    and every odometry pose after it is corrected with it. A relocalisation changes the
    correction, so the corrected pose jumps and the bridge's jump check sees it."""

    def __init__(self):
        self.correction: tuple[float, float, float] | None = None
        self.odom: tuple[float, float, float] | None = None

    def on_map_pose(self, pose: tuple[float, float, float]) -> None:
        if self.odom is not None:
            self.correction = compose(pose, inverse(self.odom))

    def on_odom(self, pose: tuple[float, float, float]) -> tuple[float, float, float] | None:
        """The map pose of this odometry pose; None before the first map pose."""
        self.odom = pose
        return None if self.correction is None else compose(self.correction, pose)
