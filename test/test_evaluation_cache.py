"""The reference-points cache (core/evaluation_cache.py): a read value is the computed one,
bit for bit; a changed input is another file; a broken file or folder is computed again."""
from __future__ import annotations

import json

import pytest

from lightplace_ros.core import evaluation_cache
from lightplace_ros.core.evaluation import (ReferencePoints, reference_points,
                                            scenario_reference_points)
from lightplace_ros.core.light.scenario import make_scenario
from lightplace_ros.core.mission import transport_basis


@pytest.fixture(scope="module")
def scenario():
    return make_scenario("A", 2, 0)


@pytest.fixture(scope="module")
def computed(scenario):
    return reference_points(scenario, transport_basis(scenario))


def _files(folder):
    return sorted((folder / "reference_points").glob("*.json"))


def test_a_cached_value_is_the_computed_one_and_is_read_back(tmp_path, monkeypatch, scenario,
                                                            computed):
    monkeypatch.setenv(evaluation_cache.CACHE_ENV, str(tmp_path))
    assert scenario_reference_points(scenario) == computed       # computed, then stored
    [stored] = _files(tmp_path)
    assert ReferencePoints(**json.loads(stored.read_text())) == computed
    # read back, not computed: a value planted in the file is what comes out
    planted = {**json.loads(stored.read_text()), "all_off": 1.25}
    stored.write_text(json.dumps(planted))
    assert scenario_reference_points(scenario).all_off == 1.25
    # another run seed of the same world shares the file; another world has its own
    assert scenario_reference_points(make_scenario("A", 2, 7)).all_off == 1.25
    assert evaluation_cache.scenario_key(make_scenario("A", 3, 0)) != stored.stem


def test_a_broken_file_or_an_unwritable_folder_is_computed_again(tmp_path, monkeypatch,
                                                                 scenario, computed):
    computations = []

    def compute():
        computations.append(1)
        return computed

    def through_cache():
        return evaluation_cache.cached("reference_points", scenario, compute,
                                       lambda stored: ReferencePoints(**stored))

    monkeypatch.setenv(evaluation_cache.CACHE_ENV, str(tmp_path))
    folder = tmp_path / "reference_points"
    folder.mkdir()
    (folder / f"{evaluation_cache.scenario_key(scenario)}.json").write_text('{"all_off": ')
    assert through_cache() == computed and len(computations) == 1    # half a file: computed
    assert through_cache() == computed and len(computations) == 1    # and stored whole
    blocked = tmp_path / "a_file"
    blocked.write_text("")
    monkeypatch.setenv(evaluation_cache.CACHE_ENV, str(blocked))     # cannot hold a folder
    assert through_cache() == computed and len(computations) == 2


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
