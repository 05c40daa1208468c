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


# --- the statistic Logprob watches -------------------------------------------------------------

def _maps(rng, n=12):
    from lightplace_ros.core.decision.trigger_statistic import BeliefMaps
    return BeliefMaps(mean=rng.uniform(0, 200, n), std=rng.uniform(1, 60, n),
                      std_unknown=rng.uniform(1, 60, n), std_configured=rng.uniform(1, 40, n))


def test_statistics_are_gaussian_log_densities_with_their_scale():
    """Each statistic is sum log N(desired | mean, s) with its own s, checked against scipy."""
    import numpy as np
    from scipy.stats import norm

    from lightplace_ros.core.decision.trigger_statistic import DesiredMapLikelihood
    rng = np.random.default_rng(4)
    desired = rng.uniform(0, 200, 12)
    at_placement, later = _maps(rng), _maps(rng)
    expected = {"exact": (later.std, later.std),
                "authors": (later.std_unknown + later.std_configured,) * 2,
                "placement": (at_placement.std, later.std)}   # frozen at the placement
    for name, (scale_later, scale_placed) in expected.items():
        statistic = DesiredMapLikelihood(desired, name)
        placed_value = statistic.placed(at_placement)
        placed_scale = {"exact": at_placement.std, "placement": at_placement.std,
                        "authors": at_placement.std_unknown + at_placement.std_configured}[name]
        assert placed_value == pytest.approx(norm.logpdf(desired, at_placement.mean, placed_scale).sum(),
                                             rel=1e-12)
        assert statistic(later) == pytest.approx(norm.logpdf(desired, later.mean, scale_later).sum(),
                                                 rel=1e-12)


def test_unknown_statistic_and_wrong_size_are_errors():
    import numpy as np

    from lightplace_ros.core.decision.trigger_statistic import DesiredMapLikelihood, StatisticError
    with pytest.raises(StatisticError, match="one of exact, authors, placement"):
        DesiredMapLikelihood(np.ones(3), "sigma")
    with pytest.raises(StatisticError, match="12 cells"):
        DesiredMapLikelihood(np.ones(3), "exact")(_maps(np.random.default_rng(0)))
