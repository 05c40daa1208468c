"""Checkpoints that outlive a node process: JSON objects in two slot files written in turn.

A node that keeps state no other node can replay (the planner's random stream) saves it here
after each decision; a restarted process reads it back. Transient-local topics cannot hold it:
their history lives in the publishing process and dies with it.

The checkpoint ``path`` lives in ``path.a`` and ``path.b``. Each save overwrites the slot that
does not hold the newest intact record, in place, with one header line (format, sequence
number, length and CRC-32 of the JSON that follows) and the JSON; a reader takes the intact
record with the highest sequence number. A writer killed mid-save leaves the other slot's
record whole. Overwriting in place costs ~0.03 ms on ext4 where writing a new file and renaming
it over the old one cost ~0.3 ms, most of it allocating the new file, on a mission's critical
path at every step.
"""
from __future__ import annotations

import json
import os
import zlib
from pathlib import Path

_MAGIC = "lightplace-checkpoint 1"
_SLOTS = (".a", ".b")
#: path -> (sequence number, slot index) of the newest record this process saved there: the
#: next save needs not read both slots again (one node process writes each checkpoint)
_saved: dict[str, tuple[int, int]] = {}
#: the field key naming the run a checkpoint belongs to (a run folder's run id)
RUN_ID = "run_id"
#: this process's run id (:func:`set_run_id`): every save carries it, every load checks it
_run_id: list[str] = []


class CheckpointError(ValueError):
    """A checkpoint file that exists but cannot be used (the message says why)."""


def set_run_id(run_id: str) -> None:
    """Stamp every later save with ``run_id`` and refuse to load a checkpoint of another run
    ('' = no run id: nothing stamped or checked)."""
    _run_id[:] = [run_id] if run_id else []


def check_run_id(path: str | Path, data: dict, run_id: str) -> None:
    """Raise CheckpointError unless ``data`` (loaded from ``path``) is of run ``run_id``."""
    found = data.get(RUN_ID)
    if found != run_id:
        names = " and ".join(str(slot) for slot in slot_files(path))
        raise CheckpointError(f"checkpoint {path} belongs to "
                              f"{'run ' + repr(found) if found else 'no named run'}, not to "
                              f"this run {run_id!r} (copied from another run folder?); delete "
                              f"{names} to start that node afresh")


def slot_files(path: str | Path) -> list[Path]:
    """The two files a checkpoint ``path`` is kept in."""
    path = Path(path)
    return [path.with_name(path.name + suffix) for suffix in _SLOTS]


def _read_slot(slot: Path) -> tuple[int, bytes] | None:
    """(sequence, JSON bytes) of the record in ``slot``; None when there is no slot file;
    raises CheckpointError for a file that is not an intact record (a save cut short, another
    file)."""
    try:
        raw = slot.read_bytes()
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise CheckpointError(f"checkpoint {slot}: {exc.strerror}") from None
    header, _, rest = raw.partition(b"\n")
    fields = header.decode("ascii", "replace").rsplit(" ", 3)
    try:
        magic, sequence, length, crc = fields[0], *map(int, fields[1:])
    except ValueError:
        raise CheckpointError(f"checkpoint {slot} is not a lightplace checkpoint") from None
    body = rest[:length]
    if magic != _MAGIC or len(body) != length or zlib.crc32(body) != crc:
        raise CheckpointError(f"checkpoint {slot} holds no intact record")
    return sequence, body


def _records(path: str | Path) -> tuple[list, list[str]]:
    """[(sequence, slot index, JSON bytes)] of the intact records, and why the others are not."""
    records, problems = [], []
    for index, slot in enumerate(slot_files(path)):
        try:
            record = _read_slot(slot)
        except CheckpointError as exc:
            problems.append(str(exc))
            continue
        if record is not None:
            records.append((record[0], index, record[1]))
    return records, problems


def save_checkpoint(path: str | Path, data: dict) -> None:
    """Save ``data``: a later ``load_checkpoint`` gets it, or the previous save if this one
    was cut short."""
    key = os.path.abspath(path)
    if key not in _saved:
        records, _ = _records(path)
        _saved[key] = max(((r[0], r[1]) for r in records), default=(0, 1))
    sequence, newest = _saved[key]
    if _run_id:
        data = {**data, RUN_ID: _run_id[0]}
    body = json.dumps(data).encode("utf-8")
    record = f"{_MAGIC} {sequence + 1} {len(body)} {zlib.crc32(body)}\n".encode("ascii") + body
    fd = os.open(slot_files(path)[1 - newest], os.O_WRONLY | os.O_CREAT, 0o644)
    try:
        os.pwrite(fd, record, 0)
    finally:
        os.close(fd)
    _saved[key] = (sequence + 1, 1 - newest)


def load_checkpoint(path: str | Path) -> dict | None:
    """The newest intact save at ``path``, or None when nothing was saved there yet."""
    records, problems = _records(path)
    names = " and ".join(str(slot) for slot in slot_files(path))
    if not records:
        if problems:
            raise CheckpointError(f"{'; '.join(problems)}; delete {names} to start afresh")
        return None
    _, index, body = max(records, key=lambda r: r[0])
    try:
        data = json.loads(body)
    except ValueError as exc:
        raise CheckpointError(f"checkpoint {slot_files(path)[index]} is not JSON ({exc}); "
                              f"delete {names} to start afresh") from None
    if not isinstance(data, dict):
        raise CheckpointError(f"checkpoint {slot_files(path)[index]} is not a JSON object; "
                              f"delete {names} to start afresh")
    if _run_id:
        check_run_id(path, data, _run_id[0])
    return data


def remove_checkpoint(path: str | Path) -> None:
    """Delete a checkpoint (both slots), e.g. before a new mission in the same folder."""
    _saved.pop(os.path.abspath(path), None)
    for slot in slot_files(path):
        slot.unlink(missing_ok=True)
