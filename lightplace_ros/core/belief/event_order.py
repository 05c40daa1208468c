"""Put mission events back in mission order, whatever order they arrive in.

A mission's belief is a pure function of its ordered events: light configurations
(``config_id``, decided at ``step``) and measurements (taken at ``step`` under ``config_id``).
The order is fixed by the lockstep protocol:
- configuration 0 comes first (decided at step 0);
- the measurement of step t (t = 1, 2, ...) comes after step t-1 and under the configuration
  active then;
- configuration k+1, decided at step s, comes right after the measurement of step s.
Events from two topics, or replayed after a restart, may arrive in any order and more than once;
``EventSequencer`` holds each until it is next and drops repeats.
"""
from __future__ import annotations

from typing import Any, Iterator


class EventSequencer:
    """Buffer out-of-order events; ``ready()`` yields those that are next, in mission order."""

    def __init__(self) -> None:
        self.config_id = -1     # the last applied configuration
        self.step = 0           # the last applied measurement's step
        self._configurations: dict[int, tuple[int, Any]] = {}
        self._measurements: dict[int, tuple[int, Any]] = {}

    def add_configuration(self, config_id: int, step: int, payload: Any) -> None:
        if config_id > self.config_id:
            self._configurations[config_id] = (step, payload)

    def add_measurement(self, step: int, config_id: int, payload: Any) -> None:
        if step > self.step:
            self._measurements[step] = (config_id, payload)

    def ready(self) -> Iterator[tuple[str, Any]]:
        """Yield ("configuration" | "measurement", payload) for every event now in order."""
        while True:
            nxt = self._configurations.get(self.config_id + 1)
            if nxt is not None and nxt[0] == self.step:
                del self._configurations[self.config_id + 1]
                self.config_id += 1
                yield "configuration", nxt[1]
                continue
            nxt = self._measurements.get(self.step + 1)
            if nxt is not None and nxt[0] == self.config_id and self.config_id >= 0:
                del self._measurements[self.step + 1]
                self.step += 1
                yield "measurement", nxt[1]
                continue
            return
