"""Simulated lux sensor of a rehearsal: the sensor's USB-serial microcontroller behind a pty.

Opens a pseudo-terminal and points the symlink ``device_link`` at it (a stale link is
replaced; a path that exists and is not a symlink is refused), so the unchanged ``serial_lux``
driver reads it with ``device`` = that link, in whichever order the two start. It writes what
a lux sketch prints, ``412.53 lx`` lines at ``rate_hz`` x ``time_scale`` (at most
``MAX_WRITE_HZ``), of the simulated truth of the seeded room
(``core.mission.SimulatedEnvironment``: the newest configuration by config id on
``light_configuration``) at the robot's cell (its ``odom`` pose in the grid frame of
``grid_origin_x/y``, ``grid_yaw``, the bridge's), in sensor units (x
``sensor_intensity_constant`` / ``INTENSITY_CONSTANT``). Before the first configuration it
writes the unknown light alone, and only while the newest ``robot_pose`` is step 0: a
restarted node's configuration history may still be on its way. The ``banner`` lines go out
each time a driver opens the port, as a board that resets on open prints its banner (lines
written before the driver opened it are flushed by the driver's own raw-mode set-up); an open
shows as the pty's speed changing from ``MARK_SPEED``, which this node sets again after each
banner.

Determinism (``core/field/simulated_sensor.py``): the j-th line of a dwell (the robot in one
cell under one configuration) is its true light plus ``dwell_noise(cell, config)[j % cycle]``,
the same in every process, so with ``cycle`` = the light sensor's ``buffer_size`` its median
of any N consecutive lines of a stop is the same. A line is written only while at most
``MAX_BACKLOG`` bytes (two lines) wait unread in the pty and j counts written lines, so what a
driver reads of a dwell is always consecutive lines, each read within about two of its polls
of being written (it stamps a line when it reads it). Not covered: this node or the driver
restarted alone while the light sensor holds part of a stop's buffer (two cycles'
starts are then mixed); a whole-graph resume restarts the light sensor too.
"""
from __future__ import annotations

import fcntl
import os
import pty
import struct
import termios
import time
import tty
from pathlib import Path

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from nav_msgs.msg import Odometry

from lightplace_msgs.msg import CellPose, LightConfiguration

from lightplace_ros import conversions
from lightplace_ros.core.field.pose_source import yaw_of
from lightplace_ros.core.field.simulated_sensor import (COMPONENT, Dwell, dwell_noise,
                                                         reading_line)
from lightplace_ros.core.light.simulated_environment import SimulatedEnvironment
from lightplace_ros.core.node_rules import rule
from lightplace_ros.nodes._spin import ParameterError, declare, run_node
from lightplace_ros.nodes.diagnostics import ERROR, NodeDiagnostics
from lightplace_ros.nodes.mission_parameters import (declare_double, declare_grid_frame,
                                                     declare_mission_parameters)
from lightplace_ros.nodes.qos import HISTORY
from lightplace_ros.nodes.serial_lux_node import POLL_PERIOD_S

#: the pty speed this node sets; a driver opening the port sets its own baud rate
MARK_SPEED = termios.B1200
#: bytes unread in the pty above which no line is written (no driver reading it)
#: bytes that may wait unread in the pty before the next reading: two lines. The driver stamps
#: a line when it reads it, so a line that waited carries the time of the read, not of the
#: light it holds: with 1024 bytes (~0.2 s of readings at 500/s) a driver that fell behind at a
#: stop took readings of the cell before it for the new stop (3 stops of 158 in one survey)
MAX_BACKLOG = 24
#: lines are written at most this often (Hz): with at most MAX_BACKLOG bytes (two lines)
#: waiting, a driver reading every POLL_PERIOD_S takes no more than two lines per read, so
#: ticking faster (a rehearsal's 50 Hz x time scale 10) only cost CPU and delivered no more
MAX_WRITE_HZ = 2 / POLL_PERIOD_S
DEFAULT_BANNER = ["lux sensor ready", "mode: continuous high-res"]


class SimulatedLuxNode(Node):
    def __init__(self, **node_options):
        super().__init__("simulated_lux", **node_options)
        self.settings, scenario = declare_mission_parameters(self)
        self.world = scenario.world
        self.env = SimulatedEnvironment(scenario, 0.0, self.settings.rng(COMPONENT))
        self.link = Path(declare(self, "device_link", "/tmp/lightplace_lux", bool, "a path",
                                 description="symlink pointed at the pty: the serial_lux "
                                 "driver's device"))
        self.sensor_constant = declare_double(
            self, "sensor_intensity_constant", 3070.811,
            "sensor units at 1 m from a light at full brightness (params/field.yaml's)", 1e-9)
        self.noise_std = declare_double(self, "noise_std", 1.0,
                                        "std of each reading's noise (model units; 0 = none)")
        self.cycle = declare(self, "cycle", 15, rule=rule("simulated_lux", "cycle"),
                             description="lines per noise cycle of a dwell: set it to the "
                             "light sensor's buffer_size")
        rate = declare_double(self, "rate_hz", 50.0, "readings per second", 1e-3)
        scale = declare_double(self, "time_scale", 1.0, "rehearsal speed-up",
                               rule=rule("simulated_lux", "time_scale"))
        settle = declare_double(self, "settle_time", 0.1, "nothing is written for this long "
                                "after the robot's cell or the configuration changed: the "
                                "configuration history comes in a burst after a restart (s)")
        # the bridge's grid transform: odometry is in the odom frame, cells in the grid's
        self.grid = declare_grid_frame(self)
        self.banner = self._declare_banner()
        self.dwell = Dwell(settle_time=settle)
        self.config_id = -1
        self.step: int | None = None     # the newest pose's: before a configuration, only 0
        self.noise = None
        self.written = 0
        self.master, self.slave = self._open_pty()
        self.diagnostics = NodeDiagnostics(self, lambda: {
            "step": -1 if self.step is None else self.step,
            "config_id": self.config_id, "readings": self.written},
            hardware_id=str(self.link))
        self.create_subscription(LightConfiguration, "light_configuration",
                                 self.on_configuration, HISTORY)
        self.create_subscription(CellPose, "robot_pose", self.on_pose, HISTORY)
        self.create_subscription(Odometry, "odom", self.on_odom, 10)
        rate = min(rate * scale, MAX_WRITE_HZ)
        self.create_timer(1.0 / rate, self.on_tick)
        self.get_logger().info(f"simulated lux sensor on {self.link} -> {os.ttyname(self.slave)}: "
                               f"level {scenario.level.name}, env {self.settings.env_seed}, "
                               f"seed {self.settings.seed}, {rate:g} readings/s")

    def _declare_banner(self) -> list[str]:
        value = self.declare_parameter("banner", DEFAULT_BANNER, ParameterDescriptor(
            description="lines printed when a driver opens the port", dynamic_typing=True,
            read_only=True)).value
        if not isinstance(value, list) or not all(isinstance(v, str) and "\n" not in v
                                                  for v in value):
            raise ParameterError(f"banner must be a list of one-line strings, got {value!r}")
        return value

    # --- the device ---------------------------------------------------------------------------
    def _open_pty(self) -> tuple[int, int]:
        if self.link.exists() and not self.link.is_symlink() or not self.link.parent.is_dir():
            raise ParameterError(f"device_link {str(self.link)!r} must be a symlink to replace "
                                 f"or a new path in an existing folder")
        master, slave = pty.openpty()   # the slave stays open: the device lives with the node
        tty.setraw(slave)
        self._mark(slave)
        os.set_blocking(master, False)
        temporary = self.link.with_name(f".{self.link.name}.{os.getpid()}")
        temporary.unlink(missing_ok=True)
        temporary.symlink_to(os.ttyname(slave))
        os.replace(temporary, self.link)
        return master, slave

    @staticmethod
    def _mark(fd: int) -> None:
        attrs = termios.tcgetattr(fd)
        attrs[4] = attrs[5] = MARK_SPEED
        termios.tcsetattr(fd, termios.TCSANOW, attrs)

    def _write(self, text: str, whatever_waits: bool = False) -> bool:
        """Write ``text`` whole, or nothing while more than ``MAX_BACKLOG`` bytes wait unread
        (``whatever_waits``: write it anyway, e.g. the banner)."""
        backlog = struct.unpack("i", fcntl.ioctl(self.slave, termios.FIONREAD, b"\0" * 4))[0]
        if backlog + len(text) > MAX_BACKLOG and not whatever_waits:
            return False
        try:
            return os.write(self.master, text.encode()) == len(text)
        except BlockingIOError:
            return False

    def destroy_node(self) -> None:
        """Unplug: the link goes (when it is still this node's) with the pty."""
        if self.link.is_symlink() and os.readlink(self.link) == os.ttyname(self.slave):
            self.link.unlink()
        for fd in (self.master, self.slave):
            os.close(fd)
        super().destroy_node()

    # --- inputs -------------------------------------------------------------------------------
    def on_configuration(self, msg: LightConfiguration) -> None:
        if msg.config_id <= self.config_id:
            return
        try:
            self.env.apply_configuration(conversions.configuration_from_msg(msg))
        except ValueError as exc:
            self._error(f"configuration {msg.config_id} not simulated: {exc}")
            return
        self.config_id = msg.config_id
        self._new_dwell(self.dwell.on_configuration(msg.config_id, time.monotonic()))
        self.get_logger().info(f"configuration {msg.config_id} in place")

    def on_pose(self, msg: CellPose) -> None:
        self.step = max(msg.step, self.step or 0)

    def on_odom(self, msg: Odometry) -> None:
        pose = msg.pose.pose
        x, y, _ = self.grid.to_grid(pose.position.x, pose.position.y,
                                    yaw_of(pose.orientation.z, pose.orientation.w))
        self._new_dwell(self.dwell.on_cell(self.world.nearest_cell((x, y)), time.monotonic()))

    def _new_dwell(self, changed: bool) -> None:
        if changed and self.dwell.cell is not None:
            self.noise = dwell_noise(self.settings.env_seed, self.settings.seed, self.dwell.cell,
                                     self.dwell.config_id, self.cycle, self.noise_std)

    # --- output -------------------------------------------------------------------------------
    def on_tick(self) -> None:
        if termios.tcgetattr(self.slave)[4] != MARK_SPEED:   # a driver opened the port
            self._mark(self.slave)
            for line in self.banner:
                self._write(line + "\n", whatever_waits=True)
        # before the first configuration only at the start (a restarted node's configuration
        # history may still be on its way; no stop after step 0 is measured without lights)
        if not self.dwell.writing(time.monotonic()) or (
                self.config_id < 0 and (self.step is None or self.step > 0)):
            return
        index = self.world.free_index[self.dwell.cell]
        if index < 0:
            return       # odometry in an obstacle cell: no light to simulate there
        truth = (self.env.scenario.unknown if self.env.true_total is None
                 else self.env.true_total)[index]
        if self._write(reading_line(truth + self.noise[self.dwell.j % self.cycle],
                                    self.sensor_constant)):
            self.dwell.j += 1
            self.written += 1

    def _error(self, message: str) -> None:
        self.get_logger().error(message)
        self.diagnostics.set(ERROR, message)


def main(args=None):
    return run_node(SimulatedLuxNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
