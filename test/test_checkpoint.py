"""Checkpoint files (core/checkpoint.py): atomic replace, clear errors for unusable files."""
import json

import pytest

from lightplace_ros.core.checkpoint import CheckpointError, load_checkpoint, save_checkpoint


def test_round_trip_and_missing(tmp_path):
    path = tmp_path / "state.json"
    assert load_checkpoint(path) is None
    state = {"step": 3, "rng": {"state": 2**100 + 7}}     # big ints survive (PCG64 state)
    save_checkpoint(path, state)
    assert load_checkpoint(path) == state
    save_checkpoint(path, {"step": 4})
    assert load_checkpoint(path) == {"step": 4}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["state.json"]   # no temporary left


@pytest.mark.parametrize("text, message", [("{not json", "is not JSON"), ("[1, 2]", "not a JSON object")])
def test_unusable_file_is_a_clear_error(tmp_path, text, message):
    path = tmp_path / "state.json"
    path.write_text(text)
    with pytest.raises(CheckpointError, match=message) as err:
        load_checkpoint(path)
    assert str(path) in str(err.value) and "delete it" in str(err.value)
