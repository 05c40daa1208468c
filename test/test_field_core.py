"""Pure parts of the field system (issue 8): go-to-cell control, calibration, stop buffer."""
from __future__ import annotations

import math

import numpy as np
import pytest

from lightplace_ros.core.field import calibration
from lightplace_ros.core.field.go_to_cell import (Command, ControllerError, ControllerParams,
                                            GoToPointController, Outcome, integrate_unicycle,
                                            wrap_angle)
from lightplace_ros.core.mission import MissionError, MissionSettings, Navigator
from lightplace_ros.core.light.scenario import make_scenario
from lightplace_ros.core.field.sensor_buffer import StopBuffer

FIELD_A = 3070.811   # the authors' field calibration (DESIGN.md)


def drive(controller, x, y, yaw, dt=0.05, t_end=60.0, speed_scale=1.0):
    t, commands = 0.0, []
    while t < t_end:
        command, outcome = controller.update(x, y, yaw, t)
        commands.append(command)
        if outcome is not Outcome.RUNNING:
            return outcome, (x, y, yaw), t, commands
        x, y, yaw = integrate_unicycle(x, y, yaw, Command(command.linear * speed_scale,
                                                          command.angular * speed_scale), dt)
        t += dt
    raise AssertionError("controller never finished")


@pytest.mark.parametrize("goal,yaw", [((0.35, 0.0), 0.0), ((0.0, 0.35), 0.0), ((-0.35, 0.0), 0.3),
                                      ((0.7, -0.35), -2.5)])
def test_controller_arrives_within_tolerance_and_limits(goal, yaw):
    params = ControllerParams(position_tolerance=0.03, max_linear=0.2, max_angular=1.0)
    outcome, (x, y, _), t, commands = drive(GoToPointController(*goal, 0.0, params), 0.0, 0.0, yaw)
    assert outcome is Outcome.ARRIVED
    assert math.hypot(goal[0] - x, goal[1] - y) <= 0.03
    assert all(abs(c.linear) <= 0.2 + 1e-12 and abs(c.angular) <= 1.0 + 1e-12 for c in commands)
    assert all(c.linear >= 0 for c in commands)       # never reverses
    assert commands[-1] == Command()                  # stops at the end
    assert t < params.timeout


def test_controller_rotates_before_driving():
    controller = GoToPointController(0.0, 0.35, 0.0)  # 90 degrees to the left
    command, outcome = controller.update(0.0, 0.0, 0.0, 0.0)
    assert outcome is Outcome.RUNNING and command.linear == 0.0 and command.angular > 0


def test_controller_times_out_when_too_slow():
    params = ControllerParams(timeout=3.0, stall_timeout=10.0)
    outcome, _, t, _ = drive(GoToPointController(0.7, 0.0, 0.0, params), 0, 0, 0, speed_scale=0.1)
    assert outcome is Outcome.TIMEOUT and 3.0 < t < 3.2
    assert "timeout" in GoToPointController.describe(
        type("C", (), {"outcome": Outcome.TIMEOUT, "start_time": 0.0, "params": params,
                       "distance": 0.5})(), 3.1)


def test_controller_reports_blocked_when_no_progress():
    params = ControllerParams(stall_timeout=1.5)
    controller = GoToPointController(0.7, 0.0, 0.0, params)
    outcome, _, t, _ = drive(controller, 0, 0, 0, speed_scale=0.0)
    assert outcome is Outcome.BLOCKED and 1.5 < t < 1.7
    assert controller.describe(t).startswith("blocked")


def test_controller_params_are_validated():
    with pytest.raises(ControllerError, match="max_linear"):
        ControllerParams(max_linear=0.0).validate()
    assert wrap_angle(3 * math.pi) == pytest.approx(-math.pi)


def test_unicycle_integration_is_exact_on_a_circle():
    x, y, yaw = 0.0, 0.0, 0.0
    for _ in range(200):
        x, y, yaw = integrate_unicycle(x, y, yaw, Command(0.1, 0.2 * math.pi), 0.05)
    assert (x, y) == pytest.approx((0.0, 0.0), abs=1e-9)  # one full turn in 10 s


# --- calibration ---------------------------------------------------------------------------
def _synthetic(rng, noise=0.02):
    d = np.repeat([0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0], 4)
    dr = np.where(np.arange(d.size) % 2 == 0, d + 0.6, np.nan)
    return calibration.synthetic_readings(FIELD_A, 0.63, 12.0, d, dr, rng, noise)


def test_calibration_recovers_the_field_constant_within_2_percent():
    for seed in range(5):
        fit = calibration.fit(_synthetic(np.random.default_rng(seed)))
        assert abs(fit.intensity_constant / FIELD_A - 1) < 0.02, fit
        assert abs(fit.reflectivity - 0.63) < 0.1
    exact = calibration.fit(_synthetic(np.random.default_rng(0), noise=0.0))
    assert exact.intensity_constant == pytest.approx(FIELD_A, rel=1e-9)
    assert exact.reflectivity == pytest.approx(0.63, rel=1e-9)


def test_calibration_csv_and_params_update(tmp_path):
    readings = _synthetic(np.random.default_rng(1))
    csv = tmp_path / "r.csv"
    rows = ["distance_m,reading,brightness,reflected_distance_m"] + [
        f"{d},{r},1.0,{'' if math.isnan(e) else e}" for d, r, e in
        zip(readings.distance, readings.reading, readings.reflected_distance)]
    csv.write_text("\n".join(rows) + "\n")
    fit = calibration.fit(calibration.load_readings(csv))
    assert abs(fit.intensity_constant / FIELD_A - 1) < 0.02
    text = "light_sensor:\n  ros__parameters:\n    sensor_intensity_constant: 0.0   # calibrate\n"
    updated = calibration.update_params_text(text, {"sensor_intensity_constant": 3070.0})
    assert "sensor_intensity_constant: 3070.0   # calibrate" in updated
    with pytest.raises(calibration.CalibrationError, match="reflectivity"):
        calibration.update_params_text(text, {"reflectivity": 0.6})
    bad = tmp_path / "bad.csv"
    bad.write_text("distance_m,reading\n1.0,abc\n")
    with pytest.raises(calibration.CalibrationError, match="not a number"):
        calibration.load_readings(bad)
    one = tmp_path / "one.csv"
    one.write_text("distance_m,reading\n1.0,100\n1.0,101\n")
    with pytest.raises(calibration.CalibrationError, match="several"):
        calibration.fit(calibration.load_readings(one))


# --- stop buffer and settings --------------------------------------------------------------
def test_stop_buffer_median_and_variance():
    buffer = StopBuffer(5, start_stamp=10.0, variance_floor=1.0)
    assert not buffer.add(999.0, 9.9)           # taken while moving
    for v in (10.0, 12.0, 11.0, 50.0, 9.0):
        assert buffer.add(v, 10.5)
    assert buffer.full and not buffer.add(1.0, 11.0)
    assert buffer.median() == 11.0
    assert buffer.variance() == pytest.approx(0.5 * math.pi * np.var([10, 12, 11, 50, 9], ddof=1) / 5)
    flat = StopBuffer(3, 0.0, variance_floor=2.0)
    for _ in range(3):
        flat.add(7.0, 1.0)
    assert flat.variance() == 2.0


def test_planner_depth_setting():
    with pytest.raises(MissionError, match="planner_depth"):
        MissionSettings(planner_depth=-1).validate()
    scenario = make_scenario("A", 1, 0)
    nav = Navigator(scenario, MissionSettings(planner_depth=7), np.random.default_rng(0))
    assert nav._planner.params.depth == 7


def test_stop_buffer_result_does_not_depend_on_the_order_of_the_readings():
    """A stop measured again after a restart sees the same readings from another start."""
    values = np.random.default_rng(3).normal(100.0, 5.0, 15)
    results = set()
    for shift in range(15):
        buffer = StopBuffer(15, 0.0, variance_floor=0.0)
        for v in np.roll(values, shift):
            buffer.add(float(v), 1.0)
        results.add((buffer.median(), buffer.variance()))
    assert len(results) == 1


def test_odometry_correction_gives_the_map_pose_between_seldom_localiser_poses():
    """AMCL's pose once, then odometry alone: the corrected pose is where the robot is in the
    map, computed here independently from the two frames' offset."""
    from lightplace_ros.core.field.pose_source import OdometryCorrection, compose, inverse
    offset = (1.5, -0.5, 0.7)                       # the map -> odom transform, unknown to it
    fused = OdometryCorrection()
    assert fused.on_odom((0.0, 0.0, 0.0)) is None   # no map pose yet: no pose at all
    robot_in_odom = (0.3, 0.2, 0.1)
    fused.on_odom(robot_in_odom)
    fused.on_map_pose(compose(offset, robot_in_odom))
    for odom in ((0.6, 0.25, 0.3), (1.0, 1.0, -2.0)):
        x, y, yaw = fused.on_odom(odom)
        c, s = math.cos(offset[2]), math.sin(offset[2])
        assert (x, y) == pytest.approx((offset[0] + c * odom[0] - s * odom[1],
                                        offset[1] + s * odom[0] + c * odom[1]))
        assert math.cos(yaw - (offset[2] + odom[2])) == pytest.approx(1.0)
    assert compose(offset, inverse(offset)) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_calibration_csv_as_a_spreadsheet_writes_it(tmp_path):
    """A UTF-8 byte-order mark and a space after each comma, as spreadsheets save CSVs."""
    path = tmp_path / "sheet.csv"
    path.write_bytes(b"\xef\xbb\xbfdistance_m, reading\r\n1.0, 100\r\n2.0, 25\r\n")
    readings = calibration.load_readings(path)
    np.testing.assert_array_equal(readings.distance, [1.0, 2.0])
    np.testing.assert_array_equal(readings.reading, [100.0, 25.0])
