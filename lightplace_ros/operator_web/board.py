"""What the operator page shows, as one JSON-ready state (no ROS, no HTTP): the world drawn once,
the mission as the graph reports it, and the open request with its answers.

The ROS side writes (``update``, ``open``); the HTTP side reads ``snapshot`` and answers the
request (``answer``). Every change bumps ``version`` and calls ``notify`` (the server wakes its
event streams). One lock guards it all: the two sides run in different threads.

A request takes one answer: the first confirm or abort, from any page, wins; a page naming
another configuration (or step) than the open one is refused, so a page still showing an older
request cannot confirm. "Placed elsewhere" reports (``move``) change the open request for every
page and end nothing.
"""
from __future__ import annotations

import threading
import time
from typing import Callable

import numpy as np

from lightplace_ros.core.light.world import Box, World
from lightplace_ros.operator_request import Outcome, Placement


def world_json(world: World) -> dict:
    """The static drawing: grid, free cells and the obstacles' shapes (metres)."""
    shapes = []
    for ob in world.obstacles:
        if isinstance(ob, Box):
            shapes.append({"box": [ob.cx, ob.cy, 2 * ob.half_w, 2 * ob.half_h]})
        else:
            shapes.append({"circle": [ob.cx, ob.cy, ob.radius]})
    return {"nx": world.nx, "ny": world.ny, "spacing": world.spacing, "origin": world.origin,
            "free": [bool(f) for f in world.free_mask], "obstacles": shapes}


class Board:
    def __init__(self, world: World, steps: int, notify: Callable[[], None] = lambda: None):
        self.world = world
        self.lock = threading.Lock()
        self.notify = notify
        self.version = 0
        self.mission: dict = {"steps": steps, "step": 0, "reconfigurations_left": None,
                              "paused": {}, "survey_stop": 0, "robot_cell": None, "route": [],
                              "measured": [], "maps": {}}
        self.placement: Placement | None = None
        self.outcome: Outcome | None = None
        self.closed = ""                   # why the request on the page ended, for every page
        self.last = ""                     # what happened to the last request

    def _changed(self) -> None:
        self.version += 1
        self.notify()

    # --- ROS side -------------------------------------------------------------------------
    def update(self, **values) -> None:
        with self.lock:
            self.mission.update(values)
            self._changed()

    def add(self, key: str, item) -> None:
        """Append to a mission list (route cells, measured cells)."""
        with self.lock:
            self.mission[key].append(item)
            self._changed()

    def open(self, placement: Placement) -> None:
        with self.lock:
            self.placement, self.outcome, self.closed = placement, None, ""
            self._changed()

    def take(self) -> Outcome | None:
        with self.lock:
            return self.outcome

    def close(self, outcome: Outcome, why: str) -> Outcome:
        """End the open request (withdrawn, stopped, timed out): no answer counts after."""
        with self.lock:
            if self.outcome is None:
                self.outcome = outcome
            self.closed = self.last = why
            self.placement = None
            self._changed()
            return self.outcome

    # --- HTTP side ------------------------------------------------------------------------
    def answer(self, action: str, config_id: int, step: int, light: int = 0,
               x: float = 0.0, y: float = 0.0) -> tuple[bool, str]:
        """One answer from a page that shows (config_id, step): (taken, what to tell it)."""
        with self.lock:
            pl = self.placement
            if pl is None or self.outcome is not None:
                return False, self.closed or self.last or "no configuration to confirm now"
            if (config_id, step) != (pl.config_id, pl.step):
                return False, (f"configuration {config_id} (step {step}) is not the open request: "
                               f"it is configuration {pl.config_id} (step {pl.step})")
            if action == "move":
                refused = pl.move(light, x, y)
                self._changed()
                return not refused, refused or f"light {light} now at ({x:.2f}, {y:.2f})"
            if action == "abort":
                self.outcome = pl.abort()
            elif action == "confirm":
                problems = pl.problems()
                if problems:
                    return False, (f"cannot confirm: {'; '.join(problems)}. Tap where it really "
                                   f"stands, or abort")
                self.outcome = pl.confirm()
            else:
                return False, f"unknown answer {action!r}"
            self.last = (f"configuration {pl.config_id}: {self.outcome.message}")
            self.placement = None
            self._changed()
            return True, self.last

    def snapshot(self) -> dict:
        with self.lock:
            pl = self.placement
            request = None if pl is None else {
                "config_id": pl.config_id, "step": pl.step,
                "waited": time.monotonic() - pl.started,
                "left": max(0.0, pl.deadline - time.monotonic()),
                "lights": [{"number": n, "x": float(p[0]), "y": float(p[1]),
                            "moved": not np.array_equal(p, pl.requested[n - 1]),
                            "brightness": None if pl.brightness is None
                            else float(pl.brightness[n - 1])}
                           for n, p in enumerate(pl.positions, 1)],
                "problems": pl.problems()}
            return {"version": self.version, "request": request, "last": self.last,
                    "mission": dict(self.mission, paused=dict(self.mission["paused"]),
                                    route=list(self.mission["route"]),
                                    measured=list(self.mission["measured"]))}
