"""Checkpoints that outlive a node process: one JSON object per file, replaced atomically.

A node that keeps state no other node can replay (the planner's random stream) writes it here
after each decision; a restarted process reads it back. Transient-local topics cannot hold it:
their history lives in the publishing process and dies with it.
"""
from __future__ import annotations

import json
import os
from pathlib import Path


class CheckpointError(ValueError):
    """A checkpoint file that exists but cannot be used (the message says why)."""


def save_checkpoint(path: str | Path, data: dict) -> None:
    """Write ``data`` to ``path`` so that a reader sees the old or the new file, never half."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data), encoding="utf-8")
    os.replace(tmp, path)


def load_checkpoint(path: str | Path) -> dict | None:
    """The checkpoint at ``path``, or None when there is none yet."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise CheckpointError(f"checkpoint {path}: {exc.strerror}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise CheckpointError(f"checkpoint {path} is not JSON ({exc.msg}); delete it to start "
                              "afresh") from None
    if not isinstance(data, dict):
        raise CheckpointError(f"checkpoint {path} is not a JSON object; delete it to start afresh")
    return data
