"""Checks made before any work starts: flag values, output paths, input files, grid size.

The argparse types (``non_negative_int``, ``positive_float``, ...) make a bad value an error
that names the flag (``argument --env-seed: must be an integer in 0..2147483647, got '-3'``); the other
checks raise UsageError with the flag and the value. All of them are cheap, so a mistake costs
a second, not a mission.
"""
from __future__ import annotations

import argparse
import math
import os
import re
from pathlib import Path

from lightplace_ros.cli.boundary import UsageError
from lightplace_ros.core.settings import INT32_MAX

FIGURE_EXTENSIONS = (".png", ".pdf", ".svg", ".jpg", ".jpeg", ".eps", ".tif", ".tiff", ".webp")
BAG_EXTENSIONS = (".mcap",)
#: the ROS_DOMAIN_ID range of ROS 2 (ros_env.isolated_env refuses anything else)
DOMAIN_IDS = range(0, 233)


def _number_type(convert, accept, allowed: str):
    """An argparse type: ``convert(text)`` must succeed and satisfy ``accept``; the error
    says what is ``allowed`` (argparse puts the flag in front)."""
    def parse(text: str):
        try:
            value = convert(text)
        except ValueError:
            value = None
        if value is None or not accept(value):
            raise argparse.ArgumentTypeError(f"must be {allowed}, got {text!r}")
        return value
    return parse


def _finite(test):
    return lambda value: math.isfinite(value) and test(value)


#: counts and seeds: the nodes take them as ROS integers, at most INT32_MAX
non_negative_int = _number_type(int, lambda v: 0 <= v <= INT32_MAX, f"an integer in 0..{INT32_MAX}")
positive_int = _number_type(int, lambda v: 1 <= v <= INT32_MAX, f"an integer in 1..{INT32_MAX}")
#: a TCP port to serve on (0: any free one)
tcp_port = _number_type(int, lambda v: 0 <= v <= 65535, "a TCP port in 1..65535 (0: any free one)")
domain_id = _number_type(int, lambda v: v in DOMAIN_IDS,
                         f"an integer in {DOMAIN_IDS.start}..{DOMAIN_IDS.stop - 1}")
#: timeouts, rates, periods
positive_float = _number_type(float, _finite(lambda v: v > 0), "a finite number > 0")
non_negative_float = _number_type(float, _finite(lambda v: v >= 0), "a finite number >= 0")
finite_float = _number_type(float, _finite(lambda v: True), "a finite number")
unit_float = _number_type(float, _finite(lambda v: 0 <= v <= 1), "a number in 0..1")


def ruled(rule):
    """An argparse type that reads a value by a node's rule (``core.node_rules.Rule``), so the
    flag refuses exactly what the node that gets it would refuse."""
    convert = rule.kind if rule.kind in (int, float) else str

    def parse(text: str):
        try:
            value = convert(text)
        except ValueError:
            value = None
        if value is None or not rule.accepts(value):
            raise argparse.ArgumentTypeError(f"must be {rule.allowed}, got {text!r}")
        return value
    return parse


def requested_domain_id(flag_value: int | None, fallback: int | None = None) -> int:
    """The run's ROS_DOMAIN_ID: ``--domain-id``, else a valid ``$ROS_DOMAIN_ID``, else
    ``fallback`` when given (0 for the real robot, the domain of the Kobuki driver started
    beside it), else a free-looking random one (``ros_env.requested_domain_id``: a rehearsal,
    a simulated graph); UsageError for a bad variable."""
    import os
    from lightplace_ros.ros_env import requested_domain_id as requested
    try:
        if flag_value is None and fallback is not None \
                and not os.environ.get("ROS_DOMAIN_ID", "").strip():
            return fallback
        return requested(flag_value)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def output_file(flag: str, path: str | Path, extensions: tuple[str, ...]) -> Path:
    """``path`` as a file this run can write: a known extension, an existing folder, and
    permission to create (or overwrite) it. Creating is tried for real (and undone), which also
    catches read-only mounts and pseudo file systems that a permission check misses."""
    path = Path(path)
    if path.suffix.lower() not in extensions:
        raise UsageError(f"{flag} {str(path)!r}: the file name must end in {', '.join(extensions)}")
    if path.is_dir():
        raise UsageError(f"{flag} {str(path)!r} is a folder; give a file name")
    folder = path.parent
    if not folder.is_dir():
        raise UsageError(f"{flag} {str(path)!r}: the folder {str(folder)!r} does not exist")
    existed = path.exists()
    try:
        with open(path, "ab"):
            pass
    except OSError as exc:
        raise UsageError(f"{flag} {str(path)!r} cannot be written: {exc.strerror}") from None
    if not existed:
        path.unlink()
    return path


#: a ROS topic name: tokens of letters, digits and _ (not starting with a digit) between
#: single slashes, optionally absolute or private (``~/``)
_TOPIC = re.compile(r"^(/|~/)?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")


def topic_names(flag: str, names) -> list[str]:
    """``names`` if each is a ROS topic name; UsageError naming the first that is not (a
    file name, a word with a dot or a blank would match no topic and record or replay
    nothing)."""
    for name in names or ():
        if not _TOPIC.match(name):
            raise UsageError(f"{flag} {name!r}: not a ROS topic name (letters, digits and _ "
                             f"between single slashes, not starting with a digit, e.g. "
                             f"/step_report)")
    return list(names or ())


def folder_to_make(flag: str, path: str | Path) -> Path:
    """``path`` (``~`` expanded) as a folder this run can make later or already has: every
    part of it that exists is a folder and the deepest one is writable. Nothing is created,
    so a usage error found after this check leaves no folder behind."""
    path = Path(path).expanduser()
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise UsageError(f"{flag} {str(path)!r}: {str(existing)!r} is a file, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise UsageError(f"{flag} {str(path)!r}: {str(existing)!r} is not writable")
    return path


def output_folder(flag: str, path: str | Path) -> Path:
    """A folder this run can write into, created (with its parents) if missing (``~``
    expanded)."""
    path = Path(path).expanduser()
    if path.exists() and not path.is_dir():
        raise UsageError(f"{flag} {str(path)!r} is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"{flag} {str(path)!r} cannot be created: {exc.strerror}") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise UsageError(f"{flag} {str(path)!r} is not writable")
    return path


def input_file(flag: str, path: str | Path, writable: bool = False) -> Path:
    """An existing regular file (that this run may rewrite in place when ``writable``)."""
    from lightplace_ros.core.params import not_a_regular_file
    path = Path(path)
    problem = not_a_regular_file(path)
    if problem:
        raise UsageError(f"{flag} {str(path)!r}: {problem}")
    mode = os.R_OK | (os.W_OK if writable else 0)
    if not os.access(path, mode):
        raise UsageError(f"{flag} {str(path)!r} is not {'writable' if writable else 'readable'}")
    return path


def yaml_mapping_file(flag: str, path: str | Path) -> Path:
    """An existing YAML file holding a mapping (a ROS parameters file, before rcl parses it)."""
    from lightplace_ros.core.params import read_yaml
    path = input_file(flag, path)
    try:
        data = read_yaml(path)
    except ValueError as exc:
        raise UsageError(f"{flag} {exc}") from None
    if not isinstance(data, dict):
        raise UsageError(f"{flag} {str(path)!r}: expected a YAML mapping (node: ros__parameters: ...)")
    return path


def level_that_fits(level_flag: str, level):
    """The task level ``level`` (name or file) loaded, after checking that a mission on its
    grid keeps the belief on its fast (dense) path and fits in the memory available;
    UsageError saying which grids fit otherwise."""
    from lightplace_ros.core.footprint import level_refusal
    from lightplace_ros.core.light.scenario import load_level

    task_level = load_level(level)
    why = level_refusal(task_level)
    if why:
        raise UsageError(f"{level_flag} {level}: {why}")
    return task_level


