"""A goal's wait for a pose that stopped coming (``core.field.pose_source.PoseWait``) and the
route controller's pause, against hand-computed cases."""
from __future__ import annotations

import pytest

from lightplace_ros.core.field.go_to_cell import ControllerParams, Outcome, RouteController
from lightplace_ros.core.field.pose_source import DRIVE, LOST, WAIT, PoseWait


def test_a_pose_gap_stops_the_goal_waits_and_drives_on_when_the_pose_is_back():
    gap = PoseWait(stale_after=1.0, wait=10.0, start=100.0)
    assert gap.update(100.5, 100.0) == (DRIVE, 0.0)          # 0.5 s old: fresh
    assert gap.update(101.0, 100.0) == (DRIVE, 0.0)          # exactly odom_timeout: fresh
    assert gap.update(101.5, 100.0) == (WAIT, 1.5)           # stale: stop and wait
    assert gap.update(105.0, 100.0) == (WAIT, 5.0)
    # the pose is back at 106.0: the goal waited from the first stale tick, 101.5
    assert gap.update(106.2, 106.0) == (DRIVE, pytest.approx(4.7))
    assert gap.update(106.3, 106.0) == (DRIVE, 0.0)          # counted once


def test_a_pose_gap_longer_than_pose_wait_fails_the_goal():
    gap = PoseWait(stale_after=1.0, wait=10.0, start=100.0)
    assert gap.update(109.0, 99.5) == (WAIT, 9.0)            # counted from the goal's start
    assert gap.update(110.0, 99.5) == (WAIT, 10.0)           # 10 s: still waiting
    assert gap.update(110.1, 99.5) == (LOST, pytest.approx(10.1))
    late = PoseWait(1.0, 10.0, start=100.0)
    assert late.update(104.0, 102.0) == (WAIT, 2.0)          # from the last pose, after start
    assert late.update(112.5, 102.0) == (LOST, 10.5)


def test_a_goal_that_starts_with_no_pose_waits_from_its_start():
    gap = PoseWait(1.0, 10.0, start=50.0)
    assert gap.update(50.0, None) == (WAIT, 0.0)
    assert gap.update(57.0, None) == (WAIT, 7.0)
    assert gap.update(58.0, 57.9) == (DRIVE, 8.0)
    assert PoseWait(1.0, 10.0, 50.0).update(60.5, None) == (LOST, 10.5)
    with pytest.raises(ValueError, match="pose_wait"):
        PoseWait(1.0, -1.0, 0.0)


def test_the_time_waited_counts_towards_neither_timeout_nor_stall():
    params = ControllerParams(timeout=10.0, stall_timeout=5.0)
    # a one-move route from (0, 0) facing +x to (1, 0): it drives at once
    stalled = RouteController([(0.0, 0.0), (1.0, 0.0)], [0, 1], 0.0, params)
    paused = RouteController([(0.0, 0.0), (1.0, 0.0)], [0, 1], 0.0, params)
    for route in (stalled, paused):
        assert route.update(0.0, 0.0, 0.0, 0.0)[1] is Outcome.RUNNING   # at waypoint 0
        assert route.update(0.5, 0.0, 0.0, 1.0)[1] is Outcome.RUNNING
    # 8 s standing still without a pose, then the same pose again at t = 9
    assert stalled.update(0.5, 0.0, 0.0, 9.0)[1] is Outcome.BLOCKED    # 8 s > stall 5 s
    paused.pause(8.0)
    assert paused.update(0.5, 0.0, 0.0, 9.0)[1] is Outcome.RUNNING
    assert paused.update(0.5, 0.0, 0.0, 14.5)[1] is Outcome.BLOCKED    # 14.5 - 1 - 8 > 5
    timed = RouteController([(0.0, 0.0), (5.0, 0.0)], [0, 1], 0.0, params)
    assert timed.update(0.0, 0.0, 0.0, 0.0)[1] is Outcome.RUNNING
    timed.pause(8.0)                 # the route's 10 s now end at 18 s
    for t in range(1, 18):           # progress every second: 0.3 m/s, no stall
        assert timed.update(0.3 * t, 0.0, 0.0, float(t))[1] is Outcome.RUNNING, t
    assert timed.update(5.0 - 0.2, 0.0, 0.0, 18.5)[1] is Outcome.TIMEOUT  # 18.5 - 8 > 10
