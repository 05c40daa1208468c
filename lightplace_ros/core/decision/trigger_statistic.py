"""The statistic a Logprob trigger watches: how plausible the desired map is under the belief.

``log L = sum_x log N(L^d_x | mean_x, s_x)`` over free cells, with the belief's mean of
``L = L^s + L^u`` and one of three per-cell scales ``s_x`` (``STATISTICS``):

- ``"exact"``: the posterior std of L, ``sqrt(var_s + var_u + 2 cov_su)``. Right as a std, but at
  a freshly measured cell it collapses to about the sensor noise, so one measurement at a cell
  the lights cannot fix (unknown light above the desired light) drops log L by thousands and
  Logprob fires on most steps.
- ``"authors"``: ``sigma_s + sigma_u``, what the paper's authors' code computed. It is an upper
  bound on the std of L (Cauchy-Schwarz) that ignores the strongly negative cross-covariance a
  measurement creates, so a measured cell keeps roughly its prior spread.
- ``"placement"``: the exact std of L *frozen at the last placement* (the belief under the new
  configuration before any measurement under it), with the current mean. log L then moves only
  when the mean moves: it measures how far the measurements since the placement have pulled the
  predicted light away from the desired map, in units of the uncertainty the placer had when it
  placed. This is our principled variant: the question a re-placement answers is "has what we
  learned changed the picture the lights were placed for?", not "how sure are we now?".

The statistic lives with the trigger (not the belief) because it is the trigger's question; it
needs only the maps a ``BeliefState`` message carries, so the placer node computes it from the
message exactly as the in-process loop computes it from the belief.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lightplace_ros.core.belief.gaussian import gaussian_log_likelihood
from lightplace_ros.core.settings import STATISTICS



class StatisticError(ValueError):
    """An unknown statistic name or maps that do not fit the desired map."""


@dataclass(frozen=True)
class BeliefMaps:
    """The per-cell outputs of a belief a statistic needs (free-cell order)."""

    mean: np.ndarray
    std: np.ndarray
    std_unknown: np.ndarray
    std_configured: np.ndarray

    @classmethod
    def of(cls, belief) -> "BeliefMaps":
        return cls(belief.mean(), belief.std(), belief.std_unknown(), belief.std_configured())


class DesiredMapLikelihood:
    """log L of the desired map under a belief, for one choice of per-cell scale."""

    def __init__(self, desired: np.ndarray, statistic: str = "exact"):
        if statistic not in STATISTICS:
            raise StatisticError(f"trigger statistic must be one of {', '.join(STATISTICS)}; "
                                 f"got {statistic!r}")
        self.desired = np.asarray(desired, dtype=float).reshape(-1)
        self.statistic = statistic
        self._frozen_std: np.ndarray | None = None

    def __call__(self, maps: BeliefMaps) -> float:
        """The statistic of the belief ``maps`` (of the active configuration)."""
        if self.statistic == "exact":
            std = maps.std
        elif self.statistic == "authors":
            std = maps.std_unknown + maps.std_configured
        else:
            std = maps.std if self._frozen_std is None else self._frozen_std
        if np.shape(maps.mean) != self.desired.shape or np.shape(std) != self.desired.shape:
            raise StatisticError(f"belief maps have {np.size(maps.mean)} cells, the desired map "
                                 f"{self.desired.size}")
        return gaussian_log_likelihood(self.desired, maps.mean, std)

    def placed(self, maps: BeliefMaps) -> float:
        """A new configuration is active with belief ``maps``: freeze its std (``placement``)
        and return the statistic under it (the value the trigger's history restarts from)."""
        self._frozen_std = np.array(maps.std, dtype=float)
        return self(maps)

    def state(self) -> dict:
        """What the statistic keeps between beliefs (the std frozen at the last placement), as
        plain JSON data (the placer node checkpoints it)."""
        return {"frozen_std": None if self._frozen_std is None else self._frozen_std.tolist()}

    def restore(self, state: dict) -> None:
        frozen = state["frozen_std"]
        self._frozen_std = None if frozen is None else np.array(frozen, dtype=float)
