"""The re-placement budget (issue 14): at most ``max_reconfigurations`` re-placements, at least
``min_steps_between_reconfigurations`` apart, around any trigger; 0 and 0 change nothing."""
import json

import pytest

from lightplace_ros.core.decision.trigger import (EveryN, FirstStep, LastStep, Logprob,
                                                  ReconfigurationBudget, TriggerError)
from lightplace_ros.core.mission import MissionError, MissionSettings, run_mission

#: a log-likelihood sequence with drops of every size (chosen by hand)
VALUES = [-100.0, -90.0, -120.0, -80.0, -79.0, -95.0, -60.0, -200.0, -61.0, -62.0, -59.0,
          -70.0, -58.0, -300.0, -57.0, -56.0, -90.0, -55.0, -54.0, -80.0]


def firings(trigger, values=VALUES):
    """Steps at which the trigger fires, with the loop's reset after the initial placement and
    after each firing."""
    trigger.reset(0)
    steps = []
    for step, value in enumerate(values, 1):
        if trigger.should_reconfigure(step, value):
            steps.append(step)
            trigger.reset(step)
    return steps


def triggers():
    return [Logprob(1.07), EveryN(3), FirstStep(), LastStep(len(VALUES))]


@pytest.mark.parametrize("index", range(4))
def test_no_limits_change_nothing(index):
    assert firings(ReconfigurationBudget(triggers()[index])) == firings(triggers()[index])


def test_at_most_max_reconfigurations():
    assert firings(EveryN(3)) == [3, 6, 9, 12, 15, 18]
    assert firings(ReconfigurationBudget(EveryN(3), max_reconfigurations=2)) == [3, 6]
    assert firings(ReconfigurationBudget(LastStep(20), max_reconfigurations=1)) == [20]


def test_at_least_min_steps_apart_counting_from_the_initial_placement():
    assert firings(ReconfigurationBudget(EveryN(1), min_steps_between=5)) == [5, 10, 15, 20]
    assert firings(ReconfigurationBudget(EveryN(1), 2, 7)) == [7, 14]


def test_a_refused_firing_is_dropped_and_the_trigger_keeps_its_history():
    free = firings(Logprob(1.07))
    assert len(free) >= 3, free
    held = ReconfigurationBudget(Logprob(1.07), min_steps_between=len(VALUES) + 1)
    assert firings(held) == []
    bare = Logprob(1.07)   # the same values, never reset: what the held trigger saw
    bare.reset(0)
    would_fire = [bare.should_reconfigure(step, v) for step, v in enumerate(VALUES, 1)]
    assert any(would_fire) and held.trigger.best == bare.best == max(VALUES)


def test_state_restores_the_same_firings():
    values = VALUES * 2
    whole = firings(ReconfigurationBudget(Logprob(1.05), 4, 2), values)
    first = ReconfigurationBudget(Logprob(1.05), 4, 2)
    first.reset(0)
    steps = []
    for step, value in enumerate(values[:15], 1):
        if first.should_reconfigure(step, value):
            steps.append(step)
            first.reset(step)
    second = ReconfigurationBudget(Logprob(1.05), 4, 2)
    second.restore(json.loads(json.dumps(first.state())))
    for step, value in enumerate(values[15:], 16):
        if second.should_reconfigure(step, value):
            steps.append(step)
            second.reset(step)
    assert steps == whole and second.reconfigurations == len(whole) == 4


@pytest.mark.parametrize("args", [(-1, 0), (0, -2), (1.5, 0)])
def test_bad_limits_are_refused(args):
    with pytest.raises(TriggerError, match="0 = unlimited"):
        ReconfigurationBudget(EveryN(2), *args)
    with pytest.raises(MissionError, match="0 = unlimited"):
        MissionSettings(max_reconfigurations=args[0],
                        min_steps_between_reconfigurations=args[1]).validate()


def test_mission_holds_the_budget_and_records_it():
    free = run_mission(MissionSettings(level="A", steps=20, trigger="every", trigger_param=2.0))
    assert free.placement_steps == [0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20]
    held = run_mission(MissionSettings(level="A", steps=20, trigger="every", trigger_param=2.0,
                                       max_reconfigurations=3,
                                       min_steps_between_reconfigurations=5))
    assert held.placement_steps == [0, 6, 12, 18]
    settings = held.to_json_dict()["settings"]
    assert (settings["max_reconfigurations"], settings["min_steps_between_reconfigurations"]) \
        == (3, 5)
