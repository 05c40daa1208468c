"""Which lines from a USB-serial light sensor are readings.

A sensor sketch prints more than readings: a banner at start-up ("BH1750 ready"), blank lines,
debug text, and a reconnect cuts a line in half. Taking the first number on any line read the
banner as 1750 lux. Here a line is a reading only when the whole stripped line matches
``line_format``, a regex with exactly one capturing group holding the number; the default is a
bare number with an optional unit ``lx``/``lux`` ("412.5", "412.5 lx", "3.2e2lux"; also nan and
inf, which the ingestion drops and counts). Lines end at ``\\n`` or ``\\r`` (CRLF makes an empty
line, and empty lines are ignored). Every other line is skipped with a reason:
- "no match": the line does not match ``line_format``;
- "not a number": it matches, but its group is not a number;
- "too long": longer than ``max_line`` bytes (noise, or a sensor that sends no line ends);
- "cut by open": the first line after the device is opened (unless a line end came first),
  which may be the tail of a line the sensor was sending when the driver (re)connected
  ("2.5 lx" of "412.5 lx"); it costs one reading per open.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

DEFAULT_LINE_FORMAT = r"(?i)([-+]?(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?|[-+]?(?:nan|inf)) ?(?:lx|lux)?"
MAX_LINE = 256
SKIP_REASONS = ("no match", "not a number", "too long", "cut by open")
_LINE_END = re.compile(rb"\r|\n")


def compile_line_format(text: str) -> re.Pattern:
    """``text`` compiled; ValueError saying why it cannot be a line format."""
    try:
        pattern = re.compile(text)
    except re.error as exc:
        raise ValueError(f"does not compile ({exc})") from None
    if pattern.groups != 1:
        raise ValueError(f"has {pattern.groups} capturing groups, needs exactly 1 (the number)")
    return pattern


@dataclass(frozen=True)
class Skipped:
    reason: str        # one of SKIP_REASONS
    text: str          # the line (cut to 60 characters)


def parse_line(pattern: re.Pattern, line: str) -> float | Skipped:
    """The reading of one line (without its line end), or why it is not one."""
    text = line.strip()
    match = pattern.fullmatch(text)
    if match is None:
        return Skipped("no match", text[:60])
    try:
        return float(match.group(1))
    except (TypeError, ValueError):      # the group did not take part, or is not a number
        return Skipped("not a number", text[:60])


class LineReader:
    """Bytes as they arrive -> readings and skipped lines. ``restart()`` after each open."""

    def __init__(self, pattern: re.Pattern, max_line: int = MAX_LINE):
        self.pattern = pattern
        self.max_line = max_line
        self.restart()

    def restart(self) -> None:
        """The device was (re)opened: what was buffered is gone and the first line may be cut."""
        self.partial = b""
        self.overlong = False
        self.after_open = True

    def feed(self, data: bytes) -> list[float | Skipped]:
        *lines, tail = _LINE_END.split(self.partial + data)
        results = [self._line(raw) for raw in lines]
        if self.overlong or len(tail) > self.max_line:
            self.overlong, tail = True, b""
        self.partial = tail
        return [r for r in results if r is not None]

    def _line(self, raw: bytes) -> float | Skipped | None:
        overlong, self.overlong = self.overlong or len(raw) > self.max_line, False
        after_open, self.after_open = self.after_open, False
        text = raw.decode("ascii", errors="replace").strip()
        if overlong:
            return Skipped("too long", text[:60])
        if not text:        # after an open too: a line end came first, so the next line is whole
            return None
        if after_open:
            return Skipped("cut by open", text[:60])
        return parse_line(self.pattern, text)
