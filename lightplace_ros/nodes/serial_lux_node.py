"""Serial lux-sensor driver: one reading per line from a USB-serial microcontroller.

Reads ``device`` (e.g. /dev/ttyACM0; a pseudo-terminal in tests) with plain file I/O, the
terminal in raw mode at ``baud`` when it is one, and publishes each reading as
``sensor_msgs/Illuminance`` on ``light_sensor/raw``, stamped when the line arrived. A line is a
reading only when it matches ``line_format`` (``core/field/serial_lines.py``: by default a bare
number with an optional ``lx``/``lux``), so a start-up banner "BH1750 ready" is not 1750 lux.
Other lines are skipped, counted by reason on ``/diagnostics`` and logged (at most every
``SKIP_LOG_PERIOD_S``). Nothing is ever invented:
- device missing or unplugged (open fails, EIO/ENXIO/ENODEV on read): an error naming the
  device, ERROR on ``/diagnostics``, and a retry to open it every ``reopen_period`` seconds;
- device open but no reading for ``silence_timeout`` seconds: an error saying so (repeated every
  ``silence_timeout``), ERROR on ``/diagnostics``.
In both cases nothing is published, so the ingestion node publishes no measurement and the
mission pauses until readings resume. A device that is there but not ours to open
(EACCES/EPERM) ends the node at once, exit code 2 and one line saying how to get access (the
``dialout`` group or a udev rule): retrying cannot help, a new group only counts from the next
login; so does a ``device`` that is a folder (the launcher does not respawn an exit 2). Code
2, as for a bad parameter: the setup must change before a rerun (1 would be a node that failed
by itself).
"""
from __future__ import annotations

import errno
import os
import stat
import sys
import termios
import time
import tty

from rclpy.node import Node
from sensor_msgs.msg import Illuminance

from lightplace_ros import conversions
from lightplace_ros.core.field.serial_lines import (DEFAULT_LINE_FORMAT, SKIP_REASONS, LineReader,
                                                   Skipped, compile_line_format)
from lightplace_ros.nodes._spin import (EXIT_PARAMETER_ERROR, NodeFinished, ParameterError, declare,
                                        events_executor, run_node)
from lightplace_ros.core.node_rules import BAUDS, rule
from lightplace_ros.nodes.mission_parameters import declare_double
from lightplace_ros.nodes.diagnostics import ERROR, OK, NodeDiagnostics
from lightplace_ros.nodes.qos import READINGS

_BAUDS = {b: getattr(termios, f"B{b}") for b in BAUDS if hasattr(termios, f"B{b}")}
_UNPLUGGED = {errno.EIO, errno.ENXIO, errno.ENODEV, errno.EBADF}
SKIP_LOG_PERIOD_S = 5.0
#: a problem that lasts (a device that stays unreadable) is said again this often (s)
REPEAT_S = 10.0


#: how often the device is read (s): every line waiting is taken, each stamped when read
POLL_PERIOD_S = 0.02

class DeviceRefused(Exception):
    """The device path can never be read as a sensor (retrying cannot help): exit 2."""


class AccessDenied(DeviceRefused):
    """The device exists but this user may not open it."""


def open_device(device: str) -> int:
    """``device`` opened for non-blocking reads; PermissionError (EACCES/EPERM) becomes
    :class:`AccessDenied`, a folder :class:`DeviceRefused`, other OSErrors (missing device)
    propagate."""
    try:
        fd = os.open(device, os.O_RDONLY | os.O_NOCTTY | os.O_NONBLOCK)
    except PermissionError as exc:
        raise AccessDenied(
            f"permission denied opening light sensor device {device} ({exc.strerror}): add your "
            f"user to the dialout group (sudo usermod -aG dialout $USER, then log out and in "
            f"again) or give it access with a udev rule; not retrying") from None
    except IsADirectoryError:
        fd = None
    if fd is None or stat.S_ISDIR(os.fstat(fd).st_mode):
        if fd is not None:
            os.close(fd)
        raise DeviceRefused(f"light sensor device {device} is a folder, not a device: give the "
                            f"sensor's serial device (e.g. /dev/ttyACM0); not retrying")
    return fd


class SerialLuxNode(Node):
    def __init__(self, **node_options):
        super().__init__("lightplace_serial_lux", **node_options)
        self.device = declare(self, "device", "/dev/ttyACM0", rule=rule("serial_lux", "device"),
                              description="serial device of the lux sensor's microcontroller "
                              "(one reading per line)")
        self.baud = declare(self, "baud", 115200, rule=rule("serial_lux", "baud"),
                            description="serial speed (baud) set "
                            "on the device when it is a terminal")
        self.silence_timeout = declare_double(self, "silence_timeout", 2.0,
                                              "report a silent sensor after this long (s)",
                                              rule=rule("serial_lux", "silence_timeout"))
        self.reopen_period = declare_double(self, "reopen_period", 1.0,
                                            "retry opening a missing device this often (s)",
                                            rule=rule("serial_lux", "reopen_period"))
        self.reading_variance = declare_double(
            self, "reading_variance", 0.0, "variance put in each Illuminance (0 = unknown)",
            rule=rule("serial_lux", "reading_variance"))
        line_format = declare(self, "line_format", DEFAULT_LINE_FORMAT, description="regex a "
                              "line must match to be a reading, its one capturing group the "
                              "number; default: a number with an optional lx/lux")
        try:
            self.reader = LineReader(compile_line_format(line_format))
        except ValueError as exc:
            raise ParameterError(f"line_format {exc}, got {line_format!r}") from None
        self.pub = self.create_publisher(Illuminance, "light_sensor/raw", READINGS)
        self.fd: int | None = None
        self.count = 0
        self.skipped = dict.fromkeys(SKIP_REASONS, 0)
        self.diagnostics = NodeDiagnostics(self, lambda: {"readings": self.count}, self.skipped,
                                           hardware_id=self.device)
        self.last_error, self.last_error_at = "", 0.0
        self.last_reading = self.get_clock().now()
        self.silent_reports = 0
        self._open()
        self.create_timer(POLL_PERIOD_S, self._poll)
        self.create_timer(self.reopen_period, self._reopen)

    # --- device ---------------------------------------------------------------------------
    def _open(self) -> None:
        try:
            fd = open_device(self.device)
        except DeviceRefused as exc:   # no access, a folder: one line, exit 2, no respawn
            print(f"{self.get_name()}: {exc}", file=sys.stderr, flush=True)
            raise NodeFinished(EXIT_PARAMETER_ERROR) from None
        except OSError as exc:
            return self._error(f"cannot open light sensor device {self.device}: {exc.strerror}; "
                               f"no readings published, retrying every {self.reopen_period:g} s")
        if os.isatty(fd):
            try:
                tty.setraw(fd)
                attrs = termios.tcgetattr(fd)
                attrs[4] = attrs[5] = _BAUDS[self.baud]
                termios.tcsetattr(fd, termios.TCSANOW, attrs)
            except termios.error as exc:
                os.close(fd)
                return self._error(f"cannot configure {self.device} as a serial port: {exc}")
        self.fd = fd
        self.reader.restart()
        self.last_reading = self.get_clock().now()
        self.silent_reports = 0
        self.last_error = ""
        self.get_logger().info(f"reading lux sensor on {self.device} at {self.baud} baud")
        self.diagnostics.set(OK, f"reading {self.device}")

    def _reopen(self) -> None:
        if self.fd is None:
            self._open()

    def _close(self, why: str) -> None:
        try:
            os.close(self.fd)
        except OSError:
            pass
        self.fd = None
        self._error(f"light sensor device {self.device} {why}; no readings published, "
                    f"retrying every {self.reopen_period:g} s")

    # --- reading --------------------------------------------------------------------------
    def _poll(self) -> None:
        if self.fd is None:
            return
        try:
            data = os.read(self.fd, 4096)
        except BlockingIOError:
            data = None
        except OSError as exc:
            if exc.errno in _UNPLUGGED:
                return self._close(f"unplugged ({exc.strerror})")
            raise
        if data:
            self._ingest(data)
        if not os.path.exists(self.device):
            return self._close("disappeared (unplugged)")
        silent = (self.get_clock().now() - self.last_reading).nanoseconds * 1e-9
        if silent > self.silence_timeout * (self.silent_reports + 1):
            self.silent_reports += 1
            self._error(f"light sensor on {self.device} silent: no reading for {silent:.1f} s; "
                        f"nothing published", force=True)

    def _ingest(self, data: bytes) -> None:
        for value in self.reader.feed(data):
            if isinstance(value, Skipped):
                self.skipped[value.reason] += 1
                self.get_logger().warning(
                    f"skipped a line from {self.device} ({value.reason}, "
                    f"{self.skipped[value.reason]} so far): {value.text!r}",
                    throttle_duration_sec=SKIP_LOG_PERIOD_S)
                continue
            now = self.get_clock().now()
            self.pub.publish(Illuminance(header=conversions.header(now.to_msg()),
                                         illuminance=value, variance=self.reading_variance))
            self.count += 1
            if self.silent_reports:
                self.get_logger().info(f"light sensor on {self.device} reading again")
                self.diagnostics.set(OK, f"reading {self.device}")
            self.silent_reports = 0
            self.last_reading = now

    # --- reporting ------------------------------------------------------------------------
    def _error(self, message: str, force: bool = False) -> None:
        # a retry loop says it once, not every second, then again every REPEAT_S while it lasts
        now = time.monotonic()
        if message != self.last_error or force or now - self.last_error_at >= REPEAT_S:
            self.get_logger().error(message)
            self.diagnostics.set(ERROR, message)
            self.last_error_at = now
        self.last_error = message


def main(args=None):
    return run_node(SerialLuxNode, args, executor_factory=events_executor)


if __name__ == "__main__":
    raise SystemExit(main())
