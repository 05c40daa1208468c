"""Reference points and per-run metrics (core/evaluation.py) against direct computations."""
import json

import numpy as np
import pytest

from lightplace_ros.core import evaluation_cache
from lightplace_ros.core.decision.placement import place_lights
from lightplace_ros.core.evaluation import (ReferencePoints, gap_closed, reference_points, regret,
                                            run_metrics, scenario_reference_points)
from lightplace_ros.core.light.scenario import make_scenario
from lightplace_ros.core.mission import transport_basis


@pytest.fixture(scope="module")
def scenario():
    return make_scenario("A", 2, 0)


@pytest.fixture(scope="module")
def refs(scenario):
    return reference_points(scenario, transport_basis(scenario))


def test_all_off_and_floor_in_closed_form(scenario, refs):
    d, u = scenario.desired, scenario.unknown
    assert refs.all_off == pytest.approx(np.sqrt(np.mean((d - u) ** 2)), rel=1e-12)
    # lights only add light: where u > d the error is at least u - d
    assert refs.floor == pytest.approx(np.sqrt(np.mean(np.where(u > d, u - d, 0.0) ** 2)), rel=1e-12)
    assert refs.unknown_above_desired == pytest.approx(np.count_nonzero(u > d) / d.size)
    assert refs.floor < refs.oracle < refs.all_off


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_oracle_beats_placements_that_do_not_know_the_truth(scenario, refs, seed):
    """The oracle's RMSE (exact truth model) is below what the robot's own placer reaches with
    the true unknown light on its 1-reflection model (other random streams than the oracle's),
    and far below it with no knowledge of L^u or with the paper's L1 objective."""
    truth = scenario.truth_model()
    points = scenario.world.cell_centres[scenario.world.free_cells]
    for unknown, objective in ((scenario.unknown, "l2"), (scenario.unknown, "l1"),
                               (np.zeros_like(scenario.unknown), "l2")):
        placed = place_lights(scenario.world, scenario.desired, unknown,
                              scenario.level.n_configured_lights, transport_basis(scenario),
                              mode="improved", rng=np.random.default_rng(seed),
                              objective=objective)
        light = scenario.unknown + truth.intensity(placed.configuration, points)
        assert refs.oracle <= np.sqrt(np.mean((scenario.desired - light) ** 2))


def test_reference_points_are_deterministic(scenario, refs):
    assert reference_points(scenario, transport_basis(scenario)) == refs


def test_run_metrics():
    refs = ReferencePoints(all_off=100.0, floor=10.0, oracle=20.0, unknown_above_desired=0.3)
    rmses = list(np.linspace(90.0, 30.0, 60))
    m = run_metrics(rmses, [0, 5, 17], refs)
    assert m["rmse_step_10"] == rmses[9] and m["rmse_step_50"] == rmses[49]
    assert m["final_rmse"] == 30.0 and m["mean_rmse"] == pytest.approx(60.0)
    assert m["gap_closed"] == pytest.approx((100 - 30) / (100 - 20)) == gap_closed(30.0, refs)
    assert m["regret"] == pytest.approx((30 - 20) / 20) == regret(30.0, refs)
    assert m["mean_gap_closed"] == pytest.approx(0.5)
    assert m["reconfigurations"] == 2 and m["reconfiguration_steps"] == [5, 17]
    short = run_metrics([5.0] * 15, [0])
    assert "rmse_step_20" not in short and "gap_closed" not in short


# --- the reference-points cache (core/evaluation_cache.py): a read value is the computed one,
# bit for bit; a changed input is another file; a broken file or folder is computed again
def _files(folder):
    return sorted((folder / "reference_points").glob("*.json"))


def test_a_cached_value_is_the_computed_one_and_is_read_back(tmp_path, monkeypatch, scenario,
                                                            refs):
    monkeypatch.setenv(evaluation_cache.CACHE_ENV, str(tmp_path))
    assert scenario_reference_points(scenario) == refs       # refs, then stored
    [stored] = _files(tmp_path)
    assert ReferencePoints(**json.loads(stored.read_text())) == refs
    # read back, not refs: a value planted in the file is what comes out
    planted = {**json.loads(stored.read_text()), "all_off": 1.25}
    stored.write_text(json.dumps(planted))
    assert scenario_reference_points(scenario).all_off == 1.25
    # another run seed of the same world shares the file; another world has its own
    assert scenario_reference_points(make_scenario("A", 2, 7)).all_off == 1.25
    assert evaluation_cache.scenario_key(make_scenario("A", 3, 0)) != stored.stem


def test_a_broken_file_or_an_unwritable_folder_is_refs_again(tmp_path, monkeypatch,
                                                                 scenario, refs):
    computations = []

    def compute():
        computations.append(1)
        return refs

    def through_cache():
        return evaluation_cache.cached("reference_points", scenario, compute,
                                       lambda stored: ReferencePoints(**stored))

    monkeypatch.setenv(evaluation_cache.CACHE_ENV, str(tmp_path))
    folder = tmp_path / "reference_points"
    folder.mkdir()
    (folder / f"{evaluation_cache.scenario_key(scenario)}.json").write_text('{"all_off": ')
    assert through_cache() == refs and len(computations) == 1    # half a file: refs
    assert through_cache() == refs and len(computations) == 1    # and stored whole
    blocked = tmp_path / "a_file"
    blocked.write_text("")
    monkeypatch.setenv(evaluation_cache.CACHE_ENV, str(blocked))     # cannot hold a folder
    assert through_cache() == refs and len(computations) == 2


def test_an_empty_cache_variable_turns_it_off(tmp_path, monkeypatch):
    monkeypatch.setenv(evaluation_cache.CACHE_ENV, "")
    assert evaluation_cache.cache_dir() is None
    monkeypatch.delenv(evaluation_cache.CACHE_ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert evaluation_cache.cache_dir() == tmp_path / "lightplace"


def test_the_key_changes_with_the_code(monkeypatch, scenario):
    before = evaluation_cache.scenario_key(scenario)
    monkeypatch.setattr(evaluation_cache, "code_fingerprint", lambda: "other code")
    assert evaluation_cache.scenario_key(scenario) != before
