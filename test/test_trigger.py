"""Re-configuration triggers on synthetic log-likelihood sequences (values chosen by hand)."""
import pytest

from lightplace_ros.core.decision.trigger import (EveryN, FirstStep, LastStep, Logprob, TriggerError,
                                         make_trigger)


def fired(trigger, values, start=1):
    """Steps at which the trigger fires; the loop's reset after each firing is applied."""
    steps = []
    for step, value in enumerate(values, start):
        if trigger.should_reconfigure(step, value):
            steps.append(step)
            trigger.reset(step)
    return steps


def test_logprob_negative_matches_paper():
    # max -100, alpha 1.07 -> threshold -107 (= alpha * max, as in the paper)
    t = Logprob(1.07)
    t.reset(0)
    assert fired(t, [-100.0, -101.0, -106.9, -107.5]) == [4]


def test_logprob_positive_needs_a_real_drop():
    # max 100 -> threshold 93; the literal alpha*max = 107 would fire at 99 already
    t = Logprob(1.07)
    t.reset(0)
    assert fired(t, [100.0, 99.0, 94.0, 92.0]) == [4]


def test_logprob_crossing_zero():
    # -2, then max 3 -> threshold 2.79
    t = Logprob(1.07)
    t.reset(0)
    assert fired(t, [-2.0, 3.0, 2.9, 2.7]) == [4]
    # a rising sequence through zero never fires
    t.reset(0)
    assert fired(t, [-5.0, -1.0, 0.0, 0.5, 2.0]) == []
    # max exactly 0: any negative value is below it
    t.reset(0)
    assert fired(t, [0.0, -1e-9]) == [2]


def test_logprob_first_step_after_reset_never_fires_and_history_restarts():
    t = Logprob(1.07)
    t.reset(0)
    assert fired(t, [-1.0, -1e6]) == [2]   # fires at 2, reset(2)
    # after the reset the old max is gone: the first value only seeds, then compare to it
    assert not t.should_reconfigure(3, -2e6)
    assert not t.should_reconfigure(4, -2.1e6)
    assert t.should_reconfigure(5, -2.2e6)


def test_logprob_reset_can_seed_with_the_new_configuration_value():
    t = Logprob(1.07)
    t.reset(5, -50.0)                       # threshold -53.5 immediately
    assert not t.should_reconfigure(6, -53.0)
    assert t.should_reconfigure(7, -54.0)


def test_logprob_alpha_one_fires_on_any_decrease():
    t = Logprob(1.0)
    t.reset(0)
    assert fired(t, [-3.0, -2.0, -2.0, -2.5]) == [4]


def test_every_n_first_step_last_step():
    values = [-1.0] * 30
    assert fired(EveryN(10), values) == [10, 20, 30]
    assert not EveryN(10).should_reconfigure(0, -1.0)
    assert fired(FirstStep(), values) == []
    assert fired(LastStep(30), values) == [30]
    assert fired(LastStep(100), values) == []


def test_make_trigger_and_errors():
    assert isinstance(make_trigger("logprob", alpha=1.1), Logprob)
    assert make_trigger("every-n", n=5).n == 5
    assert isinstance(make_trigger("First Step"), FirstStep)
    assert make_trigger("last_step", total_steps=70).total_steps == 70
    with pytest.raises(TriggerError, match="unknown trigger"):
        make_trigger("sometimes")
    with pytest.raises(TriggerError, match="bad parameters"):
        make_trigger("every_n", alpha=2)
    with pytest.raises(TriggerError):
        Logprob(0.9)
    with pytest.raises(TriggerError):
        EveryN(0)
    with pytest.raises(TriggerError):
        LastStep(0)
