"""A disk cache of each scenario's reference points (``core/evaluation.py``).

The reference points are the same for every mission of one scenario, and the oracle search
behind them costs seconds (a 3-step graph run's monitor spent 5 of its 8 s of CPU there), so
they are computed once per scenario and code and then read back: a JSON file per scenario
under ``$LIGHTPLACE_CACHE_DIR`` (else ``$XDG_CACHE_HOME/lightplace``, else
``~/.cache/lightplace``; ``LIGHTPLACE_CACHE_DIR=`` (empty) turns the cache off).

The file name is a hash of everything the numbers depend on: the scenario's level,
environment seed, regime, desired and unknown light and free cells, the numpy and scipy versions, and the source
of every module under ``lightplace_ros/core`` (any change there computes them afresh). JSON
floats round-trip exactly, so a read value is the computed one, bit for bit. A file that cannot
be read or written (a read-only home, a half-written file) is computed instead: never an error.
"""
from __future__ import annotations

import functools
import hashlib
import json
import os
from dataclasses import asdict
from pathlib import Path
from typing import Callable

import numpy as np
import scipy

CACHE_ENV = "LIGHTPLACE_CACHE_DIR"
CORE = Path(__file__).resolve().parent


def cache_dir() -> Path | None:
    """Where the cache lives, or None when it is off."""
    chosen = os.environ.get(CACHE_ENV)
    if chosen is not None:
        return Path(chosen).expanduser() if chosen else None
    return Path(os.environ.get("XDG_CACHE_HOME") or "~/.cache").expanduser() / "lightplace"


@functools.cache
def code_fingerprint() -> str:
    """A hash of the source of lightplace_ros/core and of the numerical libraries' versions."""
    digest = hashlib.sha256(f"numpy {np.__version__} scipy {scipy.__version__}".encode())
    for path in sorted(CORE.rglob("*.py")):
        digest.update(str(path.relative_to(CORE)).encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def scenario_key(scenario) -> str:
    """The cache file's name for ``scenario`` (a ``core.light.scenario.Scenario``)."""
    digest = hashlib.sha256(code_fingerprint().encode())
    # not the run seed: the reference points depend on the world, not on a run in it
    digest.update(repr((scenario.level, scenario.env_seed, scenario.regime)).encode())
    for array in (scenario.desired, scenario.unknown, scenario.world.free_cells):
        array = np.ascontiguousarray(array)
        digest.update(f"{array.dtype} {array.shape}".encode() + array.tobytes())
    return digest.hexdigest()


def cached(kind: str, scenario, compute: Callable, load: Callable):
    """``compute()``'s value for ``scenario`` (a dataclass), read from the cache when it holds
    it (``load(dict)`` rebuilds it) and stored there when not."""
    folder = cache_dir()
    if folder is None:
        return compute()
    path = folder / kind / f"{scenario_key(scenario)}.json"
    try:
        return load(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, ValueError, TypeError):
        pass
    value = compute()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        partial = path.with_name(f".{path.name}.{os.getpid()}")
        partial.write_text(json.dumps(asdict(value)), encoding="utf-8")
        os.replace(partial, path)       # whole or not at all, whoever else writes it too
    except OSError:
        pass
    return value
