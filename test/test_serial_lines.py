"""The serial lux driver takes readings only from lines that match ``line_format`` (issue 27),
and a device it may not open ends it with one line.

The recordings are what two BH1750 sketches for an Arduino print at start-up (Arduino's
``println`` ends lines with CRLF and prints floats with two decimals, "ovf" above 4.29e9):
``SKETCH`` prints a bare number with a unit, the BH1750 library's example ``BH1750test.ino``
prints "Light: 412.50 lx", which the default format refuses and a custom one accepts. They run
through the pure line reader and through the node on a pseudo-terminal.
"""
from __future__ import annotations

import errno
import os
import subprocess
from glob import glob

import pytest

from lightplace_ros.core.field.serial_lines import (DEFAULT_LINE_FORMAT, SKIP_REASONS, LineReader,
                                                   Skipped, compile_line_format, parse_line)

pytestmark = pytest.mark.timeout(180)

SKETCH = r"""
#include <Wire.h>
#include <BH1750.h>
BH1750 meter;
void setup() {
  Serial.begin(115200);
  Serial.println();
  Serial.println(F("BH1750 lux logger v1.2"));
  Wire.begin();
  Serial.println(meter.begin() ? F("BH1750 ready") : F("BH1750 not found"));
  Serial.println();
}
void loop() {
  Serial.print(meter.readLightLevel());   // -1.00 or -2.00 on an I2C error
  Serial.println(" lx");
  delay(200);
}
"""
RECONNECT = None    # the USB cable pulled and plugged back in (the sketch kept running)
#: SKETCH's start-up as the driver reads it: chunks as they came, a line cut by a reconnect
START_UP = [b"\r\nBH1750 lux logger v1.2\r\nBH1750 ready\r\n", b"\r\n412.50 lx\r\n41",
            b"3.25 lx\r\n-1.00 lx\r\n414.0", RECONNECT, b"0 lx\r\n415.75 lx\r\n",
            b"Light: 416.00 lx\r\n"]
START_UP_READINGS = [412.5, 413.25, -1.0, 415.75]   # not 1750 (banner) nor 0 (cut "414.00 lx")
#: BH1750test.ino's start-up: Serial.print("Light: "); Serial.print(lux); Serial.println(" lx");
EXAMPLE = [b"\r\nBH1750 Test begin\r\n", b"Light: 412.50 lx\r\nLight: ovf lx\r\nLight: 7.5",
           b"0 lx\r\n"]
EXAMPLE_FORMAT = r"Light: (\S+) lx"


def _read(reader: LineReader, chunks) -> list:
    out = []
    for chunk in chunks:
        if chunk is RECONNECT:
            reader.restart()
        else:
            out += reader.feed(chunk)
    return out


def _counts(results) -> dict:
    return {reason: sum(isinstance(r, Skipped) and r.reason == reason for r in results)
            for reason in SKIP_REASONS}


# --- pure ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("line, value", [
    ("412.5", 412.5), ("412.5 lx", 412.5), ("3.2e2lux", 320.0), ("412.5 LUX", 412.5),
    ("7", 7.0), (".5lx", 0.5), ("-1.00 lx", -1.0), ("  412.5 lx \r", 412.5), ("+2E-1 Lx", 0.2)])
def test_default_format_accepts_a_bare_number_with_an_optional_unit(line, value):
    assert parse_line(compile_line_format(DEFAULT_LINE_FORMAT), line) == value


@pytest.mark.parametrize("line", ["nan", "inf", "-inf lx"])
def test_default_format_passes_nan_and_inf_on_to_the_ingestion(line):
    value = parse_line(compile_line_format(DEFAULT_LINE_FORMAT), line)
    assert str(value) == line.split()[0]


@pytest.mark.parametrize("line", [
    "BH1750 ready", "1750 ready", "lux: 7", "3e2,ok", "412.5  lx", "412.5 lumen", "412.5 lxx",
    "Light: 412.5 lx", "412.5 lx 3", "1.2.3", "e5", "-", "nanlux?"])
def test_default_format_refuses_every_other_line(line):
    assert parse_line(compile_line_format(DEFAULT_LINE_FORMAT), line) == Skipped("no match", line)


def test_recorded_start_up_gives_only_the_readings():
    results = _read(LineReader(compile_line_format(DEFAULT_LINE_FORMAT)), START_UP)
    assert [r for r in results if not isinstance(r, Skipped)] == START_UP_READINGS
    assert [r for r in results if isinstance(r, Skipped)] == [
        Skipped("no match", "BH1750 lux logger v1.2"), Skipped("no match", "BH1750 ready"),
        Skipped("cut by open", "0 lx"), Skipped("no match", "Light: 416.00 lx")]


def test_first_line_after_an_open_is_dropped_unless_a_line_end_comes_first():
    reader = LineReader(compile_line_format(DEFAULT_LINE_FORMAT))
    assert reader.feed(b"5 lx\r\n7 lx\r\n") == [Skipped("cut by open", "5 lx"), 7.0]
    reader.restart()
    assert reader.feed(b"\n8 lx\n") == [8.0]


def test_library_example_needs_its_own_line_format():
    assert _counts(_read(LineReader(compile_line_format(DEFAULT_LINE_FORMAT)), EXAMPLE)) == {
        "no match": 4, "not a number": 0, "too long": 0, "cut by open": 0}
    results = _read(LineReader(compile_line_format(EXAMPLE_FORMAT)), EXAMPLE)
    assert results == [Skipped("no match", "BH1750 Test begin"), 412.5,
                       Skipped("not a number", "Light: ovf lx"), 7.5]


def test_an_overlong_line_is_skipped_once_whole():
    reader = LineReader(compile_line_format(DEFAULT_LINE_FORMAT), max_line=16)
    noise = b"\xfe\x7f" * 12                      # a wrong baud rate: bytes and no line end
    assert reader.feed(b"\n" + noise[:10]) == []
    assert reader.feed(noise[10:]) == []
    assert reader.feed(b"412.5\r\n413 lx\r\n") == [Skipped("too long", "412.5"), 413.0]
    assert reader.feed(b"1" * 17 + b"\n2\n") == [Skipped("too long", "1" * 17), 2.0]


@pytest.mark.parametrize("text, why", [
    ("(", "does not compile"), (r"\d+", "has 0 capturing groups"),
    (r"(\d+) (lx)", "has 2 capturing groups")])
def test_bad_line_format_is_refused(text, why):
    with pytest.raises(ValueError, match=why):
        compile_line_format(text)


def test_optional_group_that_did_not_match_is_not_a_number():
    pattern = compile_line_format(r"Light:(?: (\S+))? lx")
    assert parse_line(pattern, "Light: 3 lx") == 3.0
    assert parse_line(pattern, "Light: lx") == Skipped("not a number", "Light: lx")


@pytest.mark.parametrize("code", [errno.EACCES, errno.EPERM])
def test_open_device_turns_a_permission_error_into_access_denied(monkeypatch, code):
    serial_lux_node = pytest.importorskip("lightplace_ros.nodes.serial_lux_node")

    def refuse(path, flags):
        raise OSError(code, os.strerror(code), path)

    monkeypatch.setattr(serial_lux_node.os, "open", refuse)
    with pytest.raises(serial_lux_node.AccessDenied, match="sudo usermod -aG dialout"):
        serial_lux_node.open_device("/dev/ttyACM7")
    monkeypatch.undo()
    with pytest.raises(FileNotFoundError):     # a missing device is not denied: it is retried
        serial_lux_node.open_device("/dev/nonexistent_lux")


# --- through the node, on pseudo-terminals ------------------------------------------------------
def _connect(p, sensor, readings: list, line: str, watch) -> None:
    """Write numbered lines (``line`` formats the number) until the last one written arrives,
    then forget them: the driver has opened the device and its readings reach the probe."""
    sensor.write("\r\n")                            # the first line after the open is whole
    written = [1000.0]
    sensor.write(line.format(written[-1]))
    p.spin_until(lambda: readings or (written.append(written[-1] + 1)
                                      or sensor.write(line.format(written[-1]))),
                 60.0, "a first reading", watch)
    last = written[-1]
    p.spin_until(lambda: readings[-1] == last, 10.0, "the last numbered line", watch)
    readings.clear()


def _status(statuses: dict, node: str) -> dict:
    return {v.key: v.value for v in statuses[node].values} if node in statuses else {}


def test_node_reads_the_recorded_start_ups_and_counts_what_it_skipped(ros_isolation, tmp_path):
    pytest.importorskip("rclpy")
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import Illuminance
    from lightplace_ros.launcher import NodeSpec
    from lightplace_ros.nodes.qos import DIAGNOSTICS
    from field_helpers import START_TIMEOUT, PtySensor, RosProbe, launcher

    first, example = PtySensor(), PtySensor()
    link = tmp_path / "ttyLUX0"                     # what udev names the sensor, replugged
    link.symlink_to(first.device)
    specs = [NodeSpec(name="serial_lux", module="lightplace_ros.nodes.serial_lux_node",
                      parameters={"device": str(link), "reopen_period": 0.2}),
             NodeSpec(name="serial_lux_example", module="lightplace_ros.nodes.serial_lux_node",
                      parameters={"device": example.device, "line_format": EXAMPLE_FORMAT},
                      remaps={"light_sensor/raw": "example/raw"})]
    readings: list[float] = []
    example_readings: list[float] = []
    statuses: dict = {}
    with launcher(ros_isolation, specs, "serial_lines") as run:
        p = RosProbe("probe_serial_lines")
        try:
            p.node.create_subscription(Illuminance, "light_sensor/raw",
                                       lambda m: readings.append(m.illuminance), 10)
            p.node.create_subscription(Illuminance, "example/raw",
                                       lambda m: example_readings.append(m.illuminance), 10)
            p.node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: statuses.update(
                {s.name: s for s in m.status}), DIAGNOSTICS)
            p.spin_until(lambda: all("reading lux sensor on" in run.stderr(s.name) for s in specs),
                         START_TIMEOUT, "drivers opened their ptys", [run])
            _connect(p, first, readings, "{:g} lx\r\n", [run])
            _connect(p, example, example_readings, "Light: {:.2f} lx\r\n", [run])
            cut = START_UP.index(RECONNECT)
            for chunk in START_UP[:cut]:
                first.write(chunk.decode())
            for chunk in EXAMPLE:
                example.write(chunk.decode())
            p.spin_until(lambda: len(readings) == 3 and len(example_readings) == 2, 10.0,
                         "the readings before the reconnect", [run])
            first.unplug()                           # with "414.0" of "414.00 lx" sent
            link.unlink()
            p.spin_until(lambda: "unplugged" in run.stderr("serial_lux")
                         or "disappeared" in run.stderr("serial_lux"), 10.0, "unplug seen", [run])
            second = PtySensor()
            link.symlink_to(second.device)
            p.spin_until(lambda: run.stderr("serial_lux").count("reading lux sensor on") == 2,
                         10.0, "the driver reopened the sensor", [run])
            for chunk in START_UP[cut + 1:]:
                second.write(chunk.decode())
            p.spin_until(lambda: _status(statuses, "serial_lux").get("dropped: no match") == "3",
                         10.0, "the skipped lines on /diagnostics", [run])
            assert readings == START_UP_READINGS
            assert example_readings == [412.5, 7.5]
            shown = _status(statuses, "serial_lux")
            assert {k: shown[f"dropped: {k}"] for k in SKIP_REASONS} == {
                "no match": "3", "not a number": "0", "too long": "0", "cut by open": "1"}
            p.spin_until(lambda: _status(statuses, "serial_lux_example").get(
                "dropped: not a number") == "1", 10.0, "the example's skips", [run])
            assert _status(statuses, "serial_lux_example")["dropped: no match"] == "1"
            log = run.stderr("serial_lux")
            assert "(no match, 1 so far): 'BH1750 lux logger v1.2'" in log
            assert log.count("skipped a line") == 1         # throttled: the rest came within 5 s
            assert "Traceback" not in log
        finally:
            p.close()


def _denied_path(tmp_path) -> str:
    """A path whose open fails with EACCES for this user: a chmod 000 file, or for root (whom
    chmod does not stop) a write-only sysfs attribute, which the kernel refuses to open for
    reading whoever asks."""
    locked = tmp_path / "ttyACM_locked"
    locked.touch(mode=0o000)
    for path in [str(locked), *sorted(glob("/sys/bus/*/uevent")), "/sys/bus/pci/rescan"]:
        try:
            os.close(os.open(path, os.O_RDONLY | os.O_NOCTTY | os.O_NONBLOCK))
        except PermissionError:
            return path
        except OSError:
            continue
    pytest.skip("no path here refuses an open with EACCES")


@pytest.mark.parametrize("case", ["permission", "two groups", "no compile"])
def test_node_ends_with_one_line_for_a_denied_device_or_a_bad_line_format(ros_isolation,
                                                                          tmp_path, case):
    pytest.importorskip("rclpy")
    from lightplace_ros.launcher import NodeSpec

    device = _denied_path(tmp_path) if case == "permission" else "/dev/nonexistent_lux"
    line_format = {"two groups": r"(\d+) (lx)", "no compile": "([0-9"}.get(case)
    spec = NodeSpec(name="serial_lux", module="lightplace_ros.nodes.serial_lux_node",
                    parameters={"device": device, **({"line_format": line_format}
                                                     if line_format else {})})
    done = subprocess.run(spec.argv(), env=ros_isolation.env, capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    if case == "permission":
        assert lines[0].startswith(f"serial_lux: permission denied opening light sensor device "
                                   f"{device} (Permission denied): add your user to the dialout "
                                   f"group (sudo usermod -aG dialout $USER")
        assert "udev rule" in lines[0]
    else:
        why = "has 2 capturing groups" if case == "two groups" else "does not compile"
        assert lines[0].startswith(f"serial_lux: parameter error: line_format {why}")
        assert repr(line_format) in lines[0]
