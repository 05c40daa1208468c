"""Thin rclpy nodes: parameters, conversions, calls into ``lightplace_ros.core``.

A node process asked to stop while it is still importing (a SIGINT or SIGTERM in its first
second or two, e.g. a launch stopped at once) must end as a requested stop: exit 0 at once,
not a KeyboardInterrupt traceback nor a death by the signal, both logged as errors by
``ros2 launch``. So when this package is imported on the way to running a node (``python -m
lightplace_ros.nodes.<node>``, or a node's console script), the two signals end the process
with 0 until ``_spin.run_node`` installs its own handlers: nothing exists yet to clean up.
"""
import os as _os
import signal as _signal
import sys as _sys
from pathlib import Path as _Path


def _starting_a_node() -> bool:
    """True while ``python -m`` looks for a module (argv[0] is still ``-m``; only nodes are run
    so from this package) or when a node console script (``lightplace_*``, ``smoke_*``) runs."""
    program = _Path(_sys.argv[0]).name if _sys.argv and _sys.argv[0] else ""
    return program == "-m" or program.startswith(("lightplace_", "smoke_"))


if _starting_a_node():
    for _signum in (_signal.SIGINT, _signal.SIGTERM):
        _signal.signal(_signum, lambda _number, _frame: _os._exit(0))
