"""Seeded random generators, one independent stream per component.

Each component (sensor noise, planner, placer, ...) draws from its own generator derived from
the run's seeds and the component's name. A component in another process (a ROS node) derives
the same stream from the same seeds, so the node graph reproduces the in-process mission bit
for bit no matter how the components interleave in time.
"""
from __future__ import annotations

import zlib

import numpy as np


def component_rng(name: str, *seeds: int) -> np.random.Generator:
    """The generator of component ``name`` for the given seeds (stable across runs and hosts)."""
    tag = zlib.crc32(name.encode("utf-8"))
    return np.random.default_rng(np.random.SeedSequence([*(int(s) for s in seeds), tag]))
