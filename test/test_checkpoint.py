"""Checkpoint files (core/checkpoint.py): two slots written in turn, a save cut short leaves
the previous one, clear errors for unusable files."""
import json
import zlib

import pytest

from lightplace_ros.core import checkpoint
from lightplace_ros.core.checkpoint import (CheckpointError, load_checkpoint, remove_checkpoint,
                                            save_checkpoint, slot_files)


def test_round_trip_and_missing(tmp_path):
    path = tmp_path / "state.json"
    assert load_checkpoint(path) is None
    state = {"step": 3, "rng": {"state": 2**100 + 7}}     # big ints survive (PCG64 state)
    save_checkpoint(path, state)
    assert load_checkpoint(path) == state
    for step in range(4, 9):   # shorter and longer records over each other, in both slots
        data = {"step": step, "pad": "x" * (100 * (step % 3))}
        save_checkpoint(path, data)
        assert load_checkpoint(path) == data
    assert sorted(p.name for p in tmp_path.iterdir()) == ["state.json.a", "state.json.b"]
    remove_checkpoint(path)
    assert load_checkpoint(path) is None and not list(tmp_path.iterdir())


def test_a_save_cut_short_leaves_the_previous_one(tmp_path):
    path = tmp_path / "state.json"
    save_checkpoint(path, {"step": 1})
    save_checkpoint(path, {"step": 2, "pad": "y" * 500})
    newest, other = sorted(slot_files(path), key=lambda slot: -slot.stat().st_size)
    newest.write_bytes(newest.read_bytes()[:300])          # the writer died mid-save
    checkpoint._saved.clear()                                # and its process with it
    assert load_checkpoint(path) == {"step": 1}
    intact = other.read_bytes()
    save_checkpoint(path, {"step": 3})                      # the restarted process's first save
    assert other.read_bytes() == intact, "it overwrote the damaged slot, not the intact one"
    assert load_checkpoint(path) == {"step": 3}
    save_checkpoint(path, {"step": 4})                      # and then the other
    assert load_checkpoint(path) == {"step": 4}


def _record(body: bytes) -> bytes:
    return f"lightplace-checkpoint 1 1 {len(body)} {zlib.crc32(body)}\n".encode() + body


@pytest.mark.parametrize("content, message", [
    (b"{not a checkpoint", "is not a lightplace checkpoint"),
    (b"lightplace-checkpoint 1 5 10 123\n{}", "holds no intact record"),
    (_record(b"{not json"), "is not JSON"),
    (_record(json.dumps([1, 2]).encode()), "not a JSON object")])
def test_unusable_file_is_a_clear_error(tmp_path, content, message):
    path = tmp_path / "state.json"
    slot_files(path)[0].write_bytes(content)
    with pytest.raises(CheckpointError, match=message) as err:
        load_checkpoint(path)
    assert "delete" in str(err.value)
    assert all(str(slot) in str(err.value) for slot in slot_files(path))
