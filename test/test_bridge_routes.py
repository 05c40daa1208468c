"""The Turtlebot bridge on routes (issue 27): it starts where the robot stands, routes every
goal over free cells (never through an obstacle), and a SIGKILLed bridge (and stand-in)
resumes from its checkpoint with the same poses. The pure part checks the route controller
and its convergence when the stand-in runs faster than real time."""
from __future__ import annotations

import heapq
import os
import signal
from dataclasses import replace

import numpy as np
import pytest

from lightplace_ros.core.field.go_to_cell import (Command, ControllerParams, Outcome,
                                                  RouteController, integrate_unicycle)
from lightplace_ros.core.field.grid_route import grid_path
from lightplace_ros.core.light.scenario import make_scenario

SCENARIO = make_scenario("field", 1, 0)
WORLD = SCENARIO.world
FIELD = ControllerParams(max_linear=0.2, max_angular=1.0, timeout=30.0, stall_timeout=5.0)


def _detour() -> tuple[int, int]:
    """A start cell (not the scenario's) and a goal 3-5 moves away whose straight line
    crosses an obstacle."""
    for start in WORLD.free_cells:
        if start == SCENARIO.start_cell:
            continue
        for goal in WORLD.free_cells:
            a, b = WORLD.cell_centres[start], WORLD.cell_centres[goal]
            if not WORLD.line_of_sight(a, b) and 4 <= len(grid_path(WORLD, start, goal)) <= 6:
                return int(start), int(goal)
    raise AssertionError("no detour in the field world")


def _drive(route: RouteController, pose, time_scale=1.0, rate=20.0, tick=50.0, latency=0.01,
           seed=0):
    """The controller at ``rate`` against a unicycle ticking at ``tick`` Hz that moves
    ``time_scale`` times faster, poses and commands each ``latency`` late (jittered):
    (outcome, end time, trajectory, in-place turns that reversed on the same waypoint)."""
    rng = np.random.default_rng(seed)
    events, n = [(0.0, 0, "base", None), (0.0, 1, "control", None)], 2
    x, y, yaw = pose
    seen, command, trajectory, reversals, last = pose, Command(), [], 0, (None, 0.0)
    while True:
        t, _, kind, value = heapq.heappop(events)
        later = []
        if kind == "base":
            x, y, yaw = integrate_unicycle(x, y, yaw, Command(command.linear * time_scale,
                                                              command.angular * time_scale),
                                           1.0 / tick)
            trajectory.append((x, y))
            later = [(latency * rng.uniform(0.5, 2.0), "pose", (x, y, yaw)), (1.0 / tick, "base", None)]
        elif kind == "pose":
            seen = value
        elif kind == "command":
            command = value
        else:
            sent, outcome = route.update(*seen, t)
            if sent.linear == 0.0 and sent.angular != 0.0:
                reversals += last[0] == route.index and last[1] * sent.angular < 0
                last = (route.index, sent.angular)
            if outcome is not Outcome.RUNNING:
                return outcome, t, np.array(trajectory), reversals
            later = [(latency * rng.uniform(0.5, 2.0), "command", sent),
                     (rng.uniform(0.9, 1.3) / rate, "control", None)]
        for delay, what, v in later:
            heapq.heappush(events, (t + delay, n, what, v))
            n += 1


def _route(start: int, goal: int, params: ControllerParams = FIELD) -> RouteController:
    path = grid_path(WORLD, start, goal)
    return RouteController([tuple(WORLD.cell_centres[c]) for c in path], path, 0.0, params)


def test_route_controller_drives_around_the_obstacle_within_the_scaled_timeout():
    start, goal = _detour()
    route = _route(start, goal)
    assert route.moves == len(grid_path(WORLD, start, goal)) - 1 >= 3
    assert route.timeout == 30.0 * route.moves
    x, y = WORLD.cell_centres[start]
    outcome, t, trajectory, _ = _drive(route, (x, y, 0.0))
    assert outcome is Outcome.ARRIVED and route.describe(t).startswith("arrived in")
    assert np.linalg.norm(trajectory[-1] - WORLD.cell_centres[goal]) <= FIELD.position_tolerance
    assert not WORLD.in_obstacle(trajectory).any()     # the straight line would cross one
    # the timeout is per move of the route: a robot that never gets going fails after
    # moves x goal_timeout
    late = _route(start, goal, replace(FIELD, stall_timeout=1e9))
    late.update(x, y, 0.0, 0.0)
    assert late.update(x, y, 0.0, 30.0 * late.moves - 0.1)[1] is Outcome.RUNNING
    assert late.update(x, y, 0.0, 30.0 * late.moves + 0.1)[1] is Outcome.TIMEOUT
    assert late.describe(0.0).startswith(f"timeout: goal not reached within {30 * late.moves:g} s")


@pytest.mark.parametrize("time_scale, rate, converges", [(1, 20, True), (5, 20, True),
                                                         (10, 50, True), (10, 20, False)])
def test_controller_converges_at_a_time_scale_with_a_fast_enough_control_rate(
        time_scale, rate, converges):
    """Field params against a stand-in 5-10x faster than real time: no in-place turn
    reverses on the same waypoint (an oscillation) with control_rate_hz >= 5 x time_scale;
    at 10x and 20 Hz the heading overshoots back and forth."""
    here, reversals = SCENARIO.start_cell, 0
    rng = np.random.default_rng(1)
    for goal in rng.choice(WORLD.free_cells, 8):
        route = _route(here, int(goal))
        x, y = WORLD.cell_centres[here]
        outcome, _, _, turned_back = _drive(route, (x, y, 0.0), time_scale, rate)
        assert outcome is Outcome.ARRIVED
        reversals += turned_back
        here = int(goal)
    assert (reversals == 0) == converges, reversals


@pytest.mark.parametrize("latency", [0.01, 0.05, 0.1])
def test_a_goal_counts_as_reached_only_with_the_robot_at_rest_near_its_centre(latency):
    """Late poses (a loaded laptop) must not end a goal while the robot still rolls on: the
    route arrives only after the robot has stood still ``settle_time`` within
    ``settle_tolerance`` of the goal, and drives back when it came to rest farther away."""
    here = SCENARIO.start_cell
    rng = np.random.default_rng(2)
    for goal in rng.choice(WORLD.free_cells, 6):
        route = _route(here, int(goal))
        x, y = WORLD.cell_centres[here]
        outcome, _, trajectory, _ = _drive(route, (x, y, 0.0), time_scale=5, rate=50,
                                           latency=latency)
        assert outcome is Outcome.ARRIVED
        rest = trajectory[-5:]    # the base's last ticks (50 Hz): standing still
        assert np.ptp(rest, axis=0).max() < 1e-9, rest
        assert np.linalg.norm(rest[-1] - WORLD.cell_centres[goal]) <= FIELD.settle_tolerance
        here = int(goal)


# --- on the stand-in ---------------------------------------------------------------------------
rclpy = pytest.importorskip("rclpy")

from lightplace_ros.core.checkpoint import load_checkpoint  # noqa: E402
from lightplace_msgs.action import GoToCell  # noqa: E402

from bridge_helpers import ORIGIN, BridgeProbe, bridge, grid_xy, standin  # noqa: E402
from field_helpers import START_TIMEOUT, goal_outcome, launcher, send_goal  # noqa: E402

pytestmark = pytest.mark.timeout(120)


def test_mission_starts_at_the_robots_cell_and_routes_around_an_obstacle(ros_isolation):
    start, target = _detour()
    feedback = []
    with launcher(ros_isolation, [standin(start), bridge(ros_isolation)], "route") as run:
        p = BridgeProbe("probe_route")
        try:
            p.spin_until(lambda: p.poses, START_TIMEOUT, "step-0 pose", [run])
            assert (p.poses[0].step, p.poses[0].cell) == (0, start) != (0, SCENARIO.start_cell)
            result = p.goal(1, target, [run], lambda m: feedback.append(
                m.feedback.distance_remaining))
            assert result.success and result.cell == target, result.message
            moves = len(grid_path(WORLD, start, target)) - 1
            assert result.message.startswith("arrived in") and f"({moves} moves)" in result.message
            assert result.reason == GoToCell.Result.REACHED
            p.spin_until(lambda: len(p.poses) == 2, 10.0, "the arrival pose", [run])
            assert (p.poses[1].step, p.poses[1].cell) == (1, target)
            assert not WORLD.in_obstacle(np.array([grid_xy(m) for m in p.odoms])).any()
            assert feedback and max(feedback) > np.linalg.norm(
                WORLD.cell_centres[target] - WORLD.cell_centres[start]) + 0.1   # along the route
        finally:
            p.close()


def test_a_goal_repeated_while_it_runs_gets_the_outcome_of_that_drive(ros_isolation):
    """A planner or survey restarted mid-move sends its goal again: the second copy is not
    refused as 'another goal', both end with the one drive's outcome, and one pose goes out."""
    from rclpy.action import ActionClient
    from lightplace_msgs.action import GoToCell
    start, target = _detour()
    with launcher(ros_isolation, [standin(start), bridge(ros_isolation)], "repeat") as run:
        p = BridgeProbe("probe_repeat")
        try:
            p.spin_until(lambda: p.poses, START_TIMEOUT, "step-0 pose", [run])
            first = p.send(1, target, [run])
            again = send_goal(p, ActionClient(p.node, GoToCell, "go_to_cell"),
                              GoToCell.Goal(step=1, cell=int(target)), [run])
            for handle in (again, first):
                status, result = goal_outcome(p, handle, 60.0, "the drive's end", [run])
                assert result.success and result.cell == target, result.message
            p.spin_until(lambda: len(p.poses) == 2, 10.0, "the arrival pose", [run])
            assert [(m.step, m.cell) for m in p.poses] == [(0, start), (1, target)]
        finally:
            p.close()


def test_a_robot_in_an_obstacle_cell_is_an_error_and_goals_are_aborted(ros_isolation):
    inside = int(np.flatnonzero(~WORLD.free_mask)[0])
    with launcher(ros_isolation, [standin(inside), bridge(ros_isolation)], "inside") as run:
        p = BridgeProbe("probe_inside")
        try:
            p.spin_until(lambda: "inside an obstacle" in run.stderr("turtlebot_bridge"),
                         START_TIMEOUT, "the start error", [run])
            result = p.goal(1, SCENARIO.start_cell, [run])
            assert not result.success
            assert result.message == (f"the robot stands in cell {inside}, inside an obstacle: "
                                      "put it on a free cell")
            p.spin_until(lambda: p.status_with("inside an obstacle"), 10.0, "ERROR status", [run])
            assert p.status_with("inside an obstacle").level == b"\x02"
            assert p.poses == [] and "Traceback" not in run.stderr("turtlebot_bridge")
        finally:
            p.close()


def test_a_sigkilled_bridge_and_base_resume_with_the_same_poses(ros_isolation):
    """Kill both mid-goal (as a whole-graph kill would); restarted on the same checkpoint
    files the bridge publishes the same poses (stamps too), answers the arrived step at once
    and drives the interrupted goal from where the stand-in stopped."""
    checkpoints = ros_isolation.run_dir / "checkpoints"
    checkpoints.mkdir(parents=True)
    files = {"checkpoint_file": str(checkpoints / "bridge.json")}
    base = {"checkpoint_file": str(checkpoints / "kobuki.json")}
    start = SCENARIO.start_cell
    first = WORLD.move_graph[start][0]
    far = next(c for c in WORLD.free_cells if len(grid_path(WORLD, first, c)) == 8)
    with launcher(ros_isolation, [standin(start, **base)], "base1") as base_run, \
            launcher(ros_isolation, [bridge(ros_isolation, **files)], "bridge1") as bridge_run:
        watch = [base_run, bridge_run]
        p = BridgeProbe("probe_kill")
        try:
            p.spin_until(lambda: p.poses, START_TIMEOUT, "step-0 pose", watch)
            assert p.goal(1, first, watch).success
            p.spin_until(lambda: len(p.poses) == 2, 10.0, "the arrival pose", watch)
            p.send(2, far, watch)
            moved = grid_xy(p.odoms[-1])
            p.spin_until(lambda: np.hypot(*np.subtract(grid_xy(p.odoms[-1]), moved)) > 0.3,
                         30.0, "the robot on its way", watch)
            for run, name in ((bridge_run, "turtlebot_bridge"), (base_run, "kobuki")):
                os.kill(run.pid(name), signal.SIGKILL)
            p.spin_until(lambda: base_run.poll() is not None and bridge_run.poll() is not None,
                         10.0, "both processes gone")
            poses, killed_at = p.poses, grid_xy(p.odoms[-1])
        finally:
            p.close()
    saved = load_checkpoint(checkpoints / "kobuki.json")["pose"]
    saved = (saved[0] - ORIGIN[0], saved[1] - ORIGIN[1])
    assert np.hypot(*np.subtract(saved, killed_at)) < 0.1
    before = [(m.step, m.cell, m.header.stamp.sec, m.header.stamp.nanosec) for m in poses]
    with launcher(ros_isolation, [standin(start, **base)], "base2") as base_run, \
            launcher(ros_isolation, [bridge(ros_isolation, **files)], "bridge2") as bridge_run:
        watch = [base_run, bridge_run]
        p = BridgeProbe("probe_resume")
        try:
            p.spin_until(lambda: len(p.poses) == 2 and p.odoms, START_TIMEOUT, "poses again",
                         watch)
            assert [(m.step, m.cell, m.header.stamp.sec, m.header.stamp.nanosec)
                    for m in p.poses] == before
            resumed_at = grid_xy(p.odoms[0])          # the stand-in continued where it was
            assert np.hypot(*np.subtract(resumed_at, saved)) < 1e-9
            repeat = p.goal(1, first, watch)
            assert repeat.success and repeat.message == "step 1 already done"
            result = p.goal(2, far, watch)
            assert result.success, result.message
            moves = len(grid_path(WORLD, WORLD.nearest_cell(resumed_at), far)) - 1
            assert f"({moves} moves)" in result.message
            p.spin_until(lambda: len(p.poses) == 3, 10.0, "step 2's pose", watch)
            assert (p.poses[2].step, p.poses[2].cell) == (2, far)
            assert p.poses[:2] == poses[:2]
        finally:
            p.close()
