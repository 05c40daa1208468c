"""EventSequencer puts shuffled, repeated mission events back in mission order."""
import numpy as np

from lightplace_ros.core.belief.event_order import EventSequencer


def mission_events():
    """Configurations at steps 0, 3 and 5 of a 7-step mission, in true mission order."""
    events, config = [("configuration", 0, 0)], 0
    for step in range(1, 8):
        events.append(("measurement", step, config))
        if step in (3, 5):
            config += 1
            events.append(("configuration", config, step))
    return events


def feed(sequencer, event):
    kind, a, b = event
    if kind == "configuration":
        sequencer.add_configuration(a, b, event)
    else:
        sequencer.add_measurement(a, b, event)
    return [payload for _, payload in sequencer.ready()]


def test_in_order_events_pass_straight_through():
    sequencer, applied = EventSequencer(), []
    for event in mission_events():
        applied += feed(sequencer, event)
    assert applied == mission_events()


def test_shuffled_and_repeated_events_come_out_in_mission_order():
    truth = mission_events()
    rng = np.random.default_rng(3)
    for _ in range(20):
        arrivals = [truth[i] for i in rng.permutation(len(truth))] + truth[:4]
        sequencer, applied = EventSequencer(), []
        for event in arrivals:
            applied += feed(sequencer, event)
        assert applied == truth


def test_measurement_waits_for_its_configuration():
    sequencer = EventSequencer()
    assert feed(sequencer, ("measurement", 1, 0)) == []
    assert feed(sequencer, ("configuration", 0, 0)) == [("configuration", 0, 0), ("measurement", 1, 0)]
