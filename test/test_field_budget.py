"""A 70-step field-configured mission holds the operator to the re-placement budget (issue 14,
"Done means" 3): stand-ins, a pty sensor and a scripted operator on params/field.yaml as it
stands. The operator is asked at most ``max_reconfigurations`` + 1 times, at least
``min_steps_between_reconfigurations`` apart, and the placer's summary says how many times and
at which steps."""
from __future__ import annotations

import re

import pytest
import yaml

pytest.importorskip("rclpy")

from field_helpers import FIELD_PARAMS, run_field_mission  # noqa: E402

pytestmark = pytest.mark.timeout(900)
STEPS = 70


def test_seventy_step_field_mission_asks_the_operator_within_the_budget(ros_isolation):
    settings = yaml.safe_load(FIELD_PARAMS.read_text())["/**"]["ros__parameters"]
    most, apart = settings["max_reconfigurations"], settings["min_steps_between_reconfigurations"]
    assert settings["steps"] == STEPS and most > 0 and apart > 0
    run = run_field_mission(ros_isolation, STEPS, move_first_light=False, timeout=800.0,
                            turtlebot_bridge={"max_linear": 0.7, "max_angular": 3.0})
    asked = run.operator_output.count("=== configuration ")
    placed = sorted(r.step for r in run.reports.values() if r.reconfigured)
    assert sorted(run.reports) == list(range(STEPS + 1))
    assert 1 < asked <= most + 1 and asked == len(run.configs) == len(placed)
    assert placed[0] == 0 and all(b - a >= apart for a, b in zip(placed, placed[1:]))
    # the step reports carry what the budget still allows
    assert [run.reports[s].reconfigurations_left for s in placed] == \
        [most - n for n in range(len(placed))]
    summary = re.search(r"mission complete after 70 steps; lights placed (\d+) times, at steps "
                        r"\[([\d, ]*)\]", run.stderr["placer"])
    assert summary, run.stderr["placer"][-2000:]
    assert int(summary.group(1)) == asked
    assert [int(s) for s in summary.group(2).split(",")] == placed
