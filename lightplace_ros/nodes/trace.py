"""A node's step trace: one line per event of a step, for the graph's per-hop latency breakdown.

With the ``trace_file`` parameter set (``lightplace bench --only graph`` sets it, by default it
is empty and tracing costs nothing), each node appends ``<node> <event> <step> <wall time>``
lines to that file. All nodes of a graph share one file: every line is one ``write`` to a file
opened for appending, which Linux keeps whole. Wall time (``time.time``) is one clock for every
process on the machine, so an event of one node can be subtracted from another node's.
"""
from __future__ import annotations

import time

from rcl_interfaces.msg import ParameterDescriptor


class StepTrace:
    """Call ``trace(event, step)`` at each event worth timing."""

    def __init__(self, node) -> None:
        path = node.declare_parameter(
            "trace_file", "", ParameterDescriptor(
                description="append one line per step event to this file (latency breakdown; "
                            "empty: no trace)", read_only=True)).value
        self._file = open(path, "a", buffering=1, encoding="ascii") if path else None
        self._name = node.get_name()

    def __call__(self, event: str, step: int) -> None:
        if self._file is not None:
            self._file.write(f"{self._name} {event} {int(step)} {time.time():.6f}\n")
