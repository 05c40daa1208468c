"""Light-sensor ingestion node: raw readings in, validated measurements tagged with cell, step
and configuration out.

A raw ``sensor_msgs/Illuminance`` on ``light_sensor/raw`` becomes a ``lightplace_msgs/Measurement``
on ``measurement`` only when
- the value is finite, non-negative and below the saturation level (else dropped, counted, warned);
- a fresh robot pose (``robot_pose``, stamped within ``pose_timeout`` of the reading) names a
  step not measured yet (else dropped: a reading is never attributed to a guessed place);
- a light configuration is active (``light_configuration``).
The measurement topic keeps the whole mission's history (transient local), so a belief node that
restarts receives every measurement again and rebuilds its state exactly.

Restart: with ``checkpoint_file`` set, every measurement is saved there (with the run's
identity, the stamp of the step-0 ``robot_pose``) before it is published, and nothing is
published before that pose has come. A restarted light sensor with the file of this run
publishes every saved measurement again (the topic's history died with the process) and goes
on after the last one: a stop not measured yet is measured when its pose comes again from the
pose history (and, in the sim, its reading from the sim's repeats). A file of another run is
ignored (warning).

Two modes:
- ``buffer_size`` = 1 (default, the simulator graph): one reading = one measurement, as above.
- ``buffer_size`` = N > 1 (field, a driver streaming readings): when the pose of a new step
  arrives (the robot stopped), the next N valid readings stamped ``settle_time`` (0.2 s) or
  more after the stop are buffered (a BH1750 integrates light over 120-180 ms: a reading taken
  sooner still holds light from the move) and their median is the measurement, with the
  variance of a median (``core.sensor_buffer``, floored at ``measurement_variance``). Readings
  taken while moving are ignored. A sensor that stays silent for ``buffer_timeout`` seconds is
  reported (error log, ERROR on ``/diagnostics``) and nothing is published: the mission pauses
  until readings resume.
``sensor_intensity_constant`` (> 0, from ``lightplace calibrate``) converts sensor units into
the model's units (x INTENSITY_CONSTANT / sensor_intensity_constant); 0 = readings are already in
model units (the simulator).
"""
from __future__ import annotations

import math

from rclpy.node import Node
from rclpy.time import Time
from sensor_msgs.msg import Illuminance

from lightplace_msgs.msg import CellPose, LightConfiguration, Measurement

from lightplace_ros import conversions
from lightplace_ros.core.checkpoint import save_checkpoint
from lightplace_ros.core.light.scenario import INTENSITY_CONSTANT
from lightplace_ros.core.field.sensor_buffer import StopBuffer
from lightplace_ros.nodes.qos import HISTORY, LATCHED, READINGS
from lightplace_ros.core.node_rules import rule
from lightplace_ros.nodes._spin import ParameterError, declare, events_executor, run_node
from lightplace_ros.nodes.diagnostics import ERROR, OK, WARN, NodeDiagnostics
from lightplace_ros.nodes.mission_parameters import declare_checkpoint, declare_double
from lightplace_ros.nodes.trace import StepTrace



class LightSensorNode(Node):
    def __init__(self, **node_options):
        super().__init__("lightplace_light_sensor", **node_options)
        self.saturation = declare_double(self, "saturation", 1e6,
                                         "readings at or above this value are dropped (sensor units)",
                                         rule=rule("light_sensor", "saturation"))
        self.variance = declare_double(self, "measurement_variance", 1.0,
                                       "variance attached to each measurement (sensor units^2)",
                                       rule=rule("light_sensor", "measurement_variance"))
        self.pose_timeout = declare_double(self, "pose_timeout", 1.0,
                                           "a pose older than this (s) is not fresh",
                                           rule=rule("light_sensor", "pose_timeout"))
        self.buffer_size = declare(
            self, "buffer_size", 1, rule=rule("light_sensor", "buffer_size"),
            description="readings per measurement: 1 = each reading is one (sim); N > 1 = the "
            "median of N readings "
            "taken after each stop (field, a streaming driver)")
        self.settle_time = declare_double(
            self, "settle_time", 0.2, "buffered mode: readings taken this long after the stop "
            "count, earlier ones were still integrating light from the move (s)",
            rule=rule("light_sensor", "settle_time"))
        self.buffer_timeout = declare_double(
            self, "buffer_timeout", 5.0, "report a silent sensor after this long at a stop (s)",
            rule=rule("light_sensor", "buffer_timeout"))
        sensor_constant = declare_double(
            self, "sensor_intensity_constant", 0.0,
            "calibrated sensor units at 1 m from a light at full brightness; 0 = model units",
            rule=rule("light_sensor", "sensor_intensity_constant"))
        if 0.0 < sensor_constant < 1e-9:
            raise ParameterError(f"sensor_intensity_constant must be 0 or > 0, got {sensor_constant}")
        self.scale = INTENSITY_CONSTANT / sensor_constant if sensor_constant > 0 else 1.0
        self.buffer: StopBuffer | None = None
        self.buffer_pose: CellPose | None = None
        self.buffer_started = None
        self.silent_reports = 0
        self.dropped = {"not finite": 0, "negative": 0, "saturated": 0, "no fresh pose": 0}
        self.pose: CellPose | None = None
        self.pending: Illuminance | None = None
        self.last_step = 0
        self.config_id: int | None = None
        self.checkpoint_file, self.saved = declare_checkpoint(self)
        self.run_pose: list[int] | None = None   # stamp of the robot's step-0 pose: the run
        self.published: list[str] = []           # every measurement, as checkpoint text
        self.pub = self.create_publisher(Measurement, "measurement", HISTORY)
        self.trace = StepTrace(self)
        self.diagnostics = NodeDiagnostics(self, lambda: {
            "step": self.last_step, "config_id": -1 if self.config_id is None else self.config_id},
            self.dropped)
        self.create_subscription(Illuminance, "light_sensor/raw", self.on_reading, READINGS)
        # the whole history: a restarted node needs step 0's pose (the run), then the last
        self.create_subscription(CellPose, "robot_pose", self.on_pose, HISTORY)
        self.create_subscription(LightConfiguration, "light_configuration", self.on_configuration,
                                 LATCHED)
        self.create_timer(0.1, self._expire_pending)

    def on_configuration(self, msg: LightConfiguration) -> None:
        self.config_id = msg.config_id
        if self.buffer_size > 1:
            self._emit_buffered()
            return
        self._emit_if_ready()

    def _emit_buffered(self) -> None:
        """Publish the median of a full stop buffer once a configuration is active."""
        if self.buffer is None or not self.buffer.full or self.config_id is None:
            return
        buffer, pose, self.buffer = self.buffer, self.buffer_pose, None
        self.last_step = pose.step
        if self.silent_reports:
            self.get_logger().info(f"light sensor readings resumed; step {pose.step} measured")
            self.diagnostics.set(OK, f"readings resumed; step {pose.step} measured")
        self._publish(conversions.measurement_to_msg(
            pose.step, self.config_id, pose.cell, buffer.median(), buffer.variance(),
            pose.header.stamp))
        # one line a stop (a stop takes seconds in the field): `lightplace field` follows it
        self.get_logger().info(f"measured step {pose.step} at cell {pose.cell}: "
                               f"{buffer.median():.3f} (median of {len(buffer.values)})")

    def _check_silence(self) -> None:
        """While a stop's buffer is not full, report a silent sensor every buffer_timeout."""
        if self.buffer is None or self.buffer.full:
            return
        waited = (self.get_clock().now() - self.buffer_started).nanoseconds * 1e-9
        if waited <= self.buffer_timeout * (self.silent_reports + 1):
            return
        self.silent_reports += 1
        pose = self.buffer_pose
        message = (f"light sensor silent: {len(self.buffer.values)} of {self.buffer_size} readings "
                   f"in {waited:.1f} s at step {pose.step} (cell {pose.cell}); no measurement "
                   f"published, mission paused until readings resume")
        self.get_logger().error(message)
        self.diagnostics.set(ERROR, message, conversions.status_to_msg(
            f"{self.get_name()}: sensor silent", ERROR, message, {}))

    def on_pose(self, msg: CellPose) -> None:
        if self.checkpoint_file and self.run_pose is None:
            if msg.step != 0:
                return   # the run comes first: step 0's pose, the first of the history
            self.run_pose = [msg.header.stamp.sec, msg.header.stamp.nanosec]
            self._restore()
        self.pose = msg
        if self.buffer_size > 1:
            if msg.step > self.last_step and (self.buffer_pose is None
                                              or self.buffer_pose.step != msg.step):
                self.buffer_pose = msg
                self.buffer = StopBuffer(self.buffer_size,
                                         _seconds(msg.header.stamp) + self.settle_time,
                                         self.variance)
                self.buffer_started = self.get_clock().now()
                self.silent_reports = 0
            self._emit_buffered()
            return
        self._emit_if_ready()

    def on_reading(self, msg: Illuminance) -> None:
        value = msg.illuminance
        reason = ("not finite" if not math.isfinite(value) else "negative" if value < 0
                  else "saturated" if value >= self.saturation else None)
        if reason is not None:
            return self._drop(reason, value)
        if self.buffer_size > 1:
            if self.buffer is not None:  # readings while moving (no stop yet) are not used
                self.buffer.add(value * self.scale, _seconds(msg.header.stamp))
                self._emit_buffered()
            return None
        if self.pending is not None:
            self._drop("no fresh pose", self.pending.illuminance)
        self.pending = msg  # its pose may still be on its way: topics are not ordered
        self._emit_if_ready()
        return None

    def _expire_pending(self) -> None:
        """Drop a reading whose pose has not come within ``pose_timeout``."""
        if self.buffer_size > 1:
            return self._check_silence()
        if self.pending is None:
            return
        age = (self.get_clock().now() - Time.from_msg(self.pending.header.stamp)).nanoseconds
        if age * 1e-9 > self.pose_timeout:
            reading, self.pending = self.pending, None
            self._drop("no fresh pose", reading.illuminance)

    def _emit_if_ready(self) -> None:
        if self.pending is None or self.config_id is None or not self._pose_is_fresh(self.pending):
            return
        reading, self.pending = self.pending, None
        self.last_step = self.pose.step
        self._publish(conversions.measurement_to_msg(
            self.pose.step, self.config_id, self.pose.cell, reading.illuminance * self.scale,
            self.variance, reading.header.stamp))

    def _publish(self, msg: Measurement) -> None:
        """Save the measurement (with every earlier one), then publish it."""
        if self.checkpoint_file:
            self.published.append(conversions.message_to_text(msg))
            save_checkpoint(self.checkpoint_file, {"run": self.run_pose,
                                                   "measurements": self.published})
        self.pub.publish(msg)
        self.trace("measurement published", msg.step)

    def _restore(self) -> None:
        """The run is known: publish again what this run's checkpoint holds, if any."""
        saved, self.saved = self.saved, None
        if saved is None:
            return
        if saved.get("run") != self.run_pose:
            self.get_logger().warning(f"{self.checkpoint_file} is from another run; ignored")
            return
        self.published = list(saved["measurements"])
        for text in self.published:
            msg = conversions.message_from_text(text, Measurement)
            self.pub.publish(msg)
            self.last_step = msg.step
        self.get_logger().info(f"resuming after step {self.last_step}: {len(self.published)} "
                               f"measurements published again from {self.checkpoint_file}")

    def _pose_is_fresh(self, reading: Illuminance) -> bool:
        if self.pose is None or self.pose.step <= self.last_step:
            return False
        age = (Time.from_msg(reading.header.stamp) - Time.from_msg(self.pose.header.stamp)).nanoseconds
        return abs(age) * 1e-9 <= self.pose_timeout

    def _drop(self, reason: str, value: float) -> None:
        self.dropped[reason] += 1
        message = f"last dropped: {reason}"
        self.diagnostics.set(WARN, message, conversions.status_to_msg(
            f"{self.get_name()}: dropped readings", WARN, message, self.dropped))
        self.get_logger().warning(f"dropped reading {value!r}: {reason} "
                                  f"({self.dropped[reason]} so far)")


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def main(args=None):
    return run_node(LightSensorNode, args, executor_factory=events_executor)


if __name__ == "__main__":
    raise SystemExit(main())
