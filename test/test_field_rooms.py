"""The paper's systems and its two field rooms (issue 33): one meaning of "baseline" and
"proposed" everywhere, the rooms as two level files with the same boxes and desired map, and
a field run folder that says which system ran in which room. No ROS: cheap."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import yaml

from lightplace_ros.core.checkpoint import save_checkpoint, set_run_id
from lightplace_ros.core.light.scenario import load_level, make_scenario
from lightplace_ros.core.settings import (DEFAULT_SYSTEM, SYSTEMS, MissionSettings, system_of,
                                          system_settings)
from lightplace_ros.experiments.studies import SYSTEM_ARMS
from lightplace_ros.field_graph import FieldOptions, FieldRunError, prepare_run

ROOMS = ("field", "field-no-unknown")


def test_the_paper_systems_use_the_paper_placer_and_the_default_mission_is_unchanged():
    assert SYSTEMS["baseline"] == ("gp", "every", 10, "nelder-mead")
    assert SYSTEMS["proposed"] == ("factor-graph", "logprob", 1.07, "nelder-mead")
    assert SYSTEMS["proposed-improved"] == ("factor-graph", "logprob", 1.07, "improved")
    # lightplace mission without --system: the settings it always had (sample bag, outputs)
    assert MissionSettings.for_system(DEFAULT_SYSTEM) == MissionSettings()
    assert system_of(MissionSettings()) == "proposed-improved"
    assert MissionSettings.for_system("baseline").placer == "nelder-mead"
    assert MissionSettings.for_system("baseline", placer="improved").placer == "improved"
    # the system study's arms are these systems (its committed results keep their settings)
    assert SYSTEM_ARMS == {"baseline": SYSTEMS["baseline"], "proposed": SYSTEMS["proposed"],
                           "improved": SYSTEMS["proposed-improved"]}
    assert system_of({**system_settings("baseline"), "trigger_param": 5}) is None


@pytest.mark.parametrize("env_seed", [0, 1, 2, 7])
def test_the_two_field_rooms_share_boxes_desired_map_and_start(env_seed):
    with_unknown, without = (make_scenario(room, env_seed, 0) for room in ROOMS)
    assert with_unknown.world.obstacles == without.world.obstacles
    assert len(with_unknown.world.obstacles) == 5
    assert np.array_equal(with_unknown.target_lights.positions, without.target_lights.positions)
    assert np.array_equal(with_unknown.desired, without.desired)
    assert with_unknown.start_cell == without.start_cell
    assert len(with_unknown.unknown_lights.positions) == 2
    assert len(without.unknown_lights.positions) == 0 and not without.unknown.any()


def test_the_rooms_differ_only_in_their_lights():
    a, b = (load_level(room) for room in ROOMS)
    assert (a.n_unknown_lights, a.n_configured_lights) == (2, 4)
    assert (b.n_unknown_lights, b.n_configured_lights) == (0, 5)
    same = ("n_obstacles", "obstacle_side_range", "n_target_lights", "reflectivity", "grid",
            "spacing", "clip_distance", "obstacles", "target_lights")
    assert all(getattr(a, name) == getattr(b, name) for name in same)


def _params(folder):
    return yaml.safe_load((folder / "params.yaml").read_text())


def test_a_field_run_folder_names_its_system_and_room_and_keeps_them_on_resume(tmp_path):
    source = tmp_path / "field.yaml"
    source.write_text(yaml.safe_dump({
        "/**": {"ros__parameters": {"level": "field", "model": "factor-graph",
                                    "placer": "improved", "steps": 70}},
        "placer": {"ros__parameters": {"placer": "improved", "other": 1}}}))
    options = FieldOptions(rehearsal=True, operator="scripted", system="baseline",
                           level="field-no-unknown")
    run = prepare_run(source, options, tmp_path / "runs")
    params = _params(run.folder)
    for section in ("/**", "placer"):   # a node's own setting would beat /**: overridden too
        assert params[section]["ros__parameters"]["placer"] == "nelder-mead"
    everyone = params["/**"]["ros__parameters"]
    assert {k: everyone[k] for k in ("model", "trigger", "trigger_param", "placer")} == {
        "model": "gp", "trigger": "every", "trigger_param": 10.0, "placer": "nelder-mead"}
    assert isinstance(everyone["trigger_param"], float)   # a ROS double: 10 would stop the nodes
    assert load_level(everyone["level"]).name == "field-no-unknown"   # (or the folder's copy)
    assert params["placer"]["ros__parameters"]["other"] == 1
    saved = yaml.safe_load((run.folder / "run.yaml").read_text())
    assert saved["system"] == "baseline" and saved["level"] == "field-no-unknown"
    # resumed: its own system; another one is refused, naming both
    rehearsal = FieldOptions(rehearsal=True, operator="scripted")
    set_run_id(run.run_id)
    try:
        save_checkpoint(run.checkpoint("planner"), {"step": 3})
    finally:
        set_run_id("")
    again = prepare_run(source, replace(rehearsal, system="baseline"), tmp_path / "runs",
                        resume=run.folder)
    assert again.options.system == "baseline" and again.resumed
    with pytest.raises(FieldRunError, match="'baseline' system.*'proposed'"):
        prepare_run(source, replace(rehearsal, system="proposed"), tmp_path / "runs",
                    resume=run.folder)
    with pytest.raises(FieldRunError, match="level 'field'"):
        prepare_run(source, replace(rehearsal, level="field"), tmp_path / "runs",
                    resume=run.folder)


def test_an_unknown_system_is_refused_before_any_folder(tmp_path):
    with pytest.raises(FieldRunError, match="system must be one of"):
        prepare_run(tmp_path / "none.yaml", FieldOptions(system="best"), tmp_path / "runs")
    assert not (tmp_path / "runs").exists()


def test_a_level_of_another_size_brings_its_grid_into_the_run(tmp_path):
    """``--level warehouse57`` with the package's 13x13 field params file (issue 34): the run's
    params file gets the level's grid for every node (each checks grid_nx/grid_ny against its
    level) instead of a refusal that needed a params file of its own."""
    import argparse

    from field_helpers import FIELD_PARAMS

    from lightplace_ros.cli.field import _with_system_and_level
    args = argparse.Namespace(level="warehouse57", system=None, config_dir=str(tmp_path))
    options = _with_system_and_level(args, FieldOptions(rehearsal=True, operator="scripted"))
    run = prepare_run(FIELD_PARAMS, options, tmp_path / "runs")
    everyone = _params(run.folder)["/**"]["ros__parameters"]
    assert (everyone["grid_nx"], everyone["grid_ny"]) == (57, 57)
    assert load_level(everyone["level"]).grid == (57, 57)
