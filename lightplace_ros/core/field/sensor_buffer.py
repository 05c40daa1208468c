"""Buffered light measurement at a stop: the median of N readings and its variance.

A commodity lux sensor is noisy and a light can flicker, so in the field the robot stops at a
cell, collects ``size`` readings taken after it stopped, and reports their median. The variance
reported with it is the large-sample variance of a median, (pi/2) s^2 / n with s^2 the readings'
sample variance, floored at ``variance_floor`` (identical quantised readings would otherwise
claim a zero-noise measurement).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class StopBuffer:
    """Readings of one stop. ``add`` until ``full``; then ``median`` / ``variance``."""

    size: int
    start_stamp: float                  # the stop's time (s): earlier readings were taken moving
    variance_floor: float = 1.0
    values: list[float] = field(default_factory=list)

    def __post_init__(self) -> None:
        if int(self.size) != self.size or self.size < 1:
            raise ValueError(f"buffer size must be a positive integer, got {self.size}")

    def add(self, value: float, stamp: float) -> bool:
        """Add a reading taken at ``stamp``; False (ignored) when taken before the stop or
        once the buffer is full."""
        if stamp < self.start_stamp or self.full:
            return False
        self.values.append(float(value))
        return True

    @property
    def full(self) -> bool:
        return len(self.values) >= self.size

    def median(self) -> float:
        return float(np.median(self.values))

    def variance(self) -> float:
        """The variance of the median, from the readings' spread; a function of the set of
        readings alone (summed in sorted order: the same readings taken in another order give
        the same bits, so a stop measured again after a restart gives the same value)."""
        n = len(self.values)
        spread = float(np.var(np.sort(self.values), ddof=1)) if n > 1 else 0.0
        return max(self.variance_floor, 0.5 * math.pi * spread / n)
