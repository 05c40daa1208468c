"""The in-process mission loop: seeded, complete, and clear about bad settings."""
import json
import subprocess
import sys

import pytest

from lightplace_ros.core.mission import MissionError, MissionSettings, run_mission


def test_same_seeds_same_mission_json():
    settings = MissionSettings.for_system("baseline", level="A", steps=12)
    first = run_mission(settings).to_json_dict(timings=False)
    second = run_mission(settings).to_json_dict(timings=False)
    assert json.dumps(first) == json.dumps(second)
    assert first["placement_steps"][:2] == [0, 10], "Every 10 re-configures at step 10"
    assert len(first["path"]) == 13 and len(first["rmse_per_step"]) == 12


def test_other_seed_other_start():
    a = run_mission(MissionSettings(steps=2, seed=0)).path[0]
    b = run_mission(MissionSettings(steps=2, seed=5)).path[0]
    assert a != b


@pytest.mark.parametrize("override", [dict(model="kalman"), dict(steps=0), dict(placer="magic"),
                                      dict(trigger="every", trigger_param=2.5)])
def test_bad_settings_raise_clear_errors(override):
    with pytest.raises(MissionError):
        settings = MissionSettings(**override)
        settings.validate()
        run_mission(settings)


def test_cli_reports_bad_flags_without_traceback():
    proc = subprocess.run([sys.executable, "-m", "lightplace_ros.cli", "mission", "--steps", "0", "--json"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "argument --steps: must be an integer in 1..2147483647" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_a_proposed_plan_changes_nothing_until_adopted_and_then_equals_update():
    """``Navigator.propose`` (the planner node's plan ahead of the step report) leaves queue and
    random stream as they were; adopting it gives the state ``update`` gives, bit for bit; a
    discarded proposal leaves the next plans as if it had never been made; a proposal made
    before the navigator changed is refused."""
    import numpy as np

    from lightplace_ros.core.mission import Navigator, make_belief, snapshot_of
    from lightplace_ros.core.light.scenario import make_scenario

    settings = MissionSettings(level="A", env_seed=1, seed=0)
    scenario = make_scenario("A", 1, 0)
    belief = make_belief("factor-graph", scenario.world)
    belief.set_configuration(0, np.zeros(scenario.world.free_cells.size))
    proposing = Navigator(scenario, settings, settings.rng("planner"))
    updating = Navigator(scenario, settings, settings.rng("planner"))
    cell = scenario.start_cell
    for step in range(5):
        snapshot = snapshot_of(belief, cell, updating.depth)
        before = json.dumps(proposing.state())
        proposed = proposing.propose(cell, snapshot)
        assert json.dumps(proposing.state()) == before
        if step % 2:     # a re-configuration: the proposal is dropped, the plan made again
            proposing.update(cell, snapshot, replan=True)
        else:
            proposing.adopt(proposed)
        updating.update(cell, snapshot, replan=True)
        assert proposing.last_plan.cells == updating.last_plan.cells
        assert proposing.state() == updating.state()
        assert not proposing.is_current(proposed)
        with pytest.raises(ValueError, match="earlier state"):
            proposing.adopt(proposed)
        cell = updating.next_cell()
        assert proposing.next_cell() == cell
        belief.add_measurement(cell, 30.0 + 7 * step)


def test_navigator_restored_from_its_state_decides_the_same():
    """A planner restarted from ``Navigator.state()`` (JSON round trip) continues exactly as the
    original would have: same plans, same queue, same random stream."""
    import numpy as np

    from lightplace_ros.core.mission import Navigator, make_belief, snapshot_of
    from lightplace_ros.core.light.scenario import make_scenario

    settings = MissionSettings(level="A", env_seed=1, seed=0, planner_depth=4)
    scenario = make_scenario("A", 1, 0)
    belief = make_belief("factor-graph", scenario.world)
    belief.set_configuration(0, np.zeros(scenario.world.free_cells.size))
    original = Navigator(scenario, settings, settings.rng("planner"))
    cell = scenario.start_cell
    for step in range(6):   # move and measure a few cells so the belief changes
        original.update(cell, snapshot_of(belief, cell, original.depth), replan=step % 2 == 0)
        cell = original.next_cell()
        belief.add_measurement(cell, 50.0 + step)
    saved = json.loads(json.dumps(original.state()))
    restarted = Navigator(scenario, settings, np.random.default_rng(12345))
    restarted.restore(saved)
    for step in range(4):
        for nav in (original, restarted):
            nav.update(cell, snapshot_of(belief, cell, nav.depth), replan=True)
        assert restarted.queue == original.queue and restarted.last_plan.cells == original.last_plan.cells
        cell = original.next_cell()
        assert restarted.next_cell() == cell
        belief.add_measurement(cell, 40.0)
