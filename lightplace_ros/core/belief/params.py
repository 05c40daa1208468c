"""Parameters of the two beliefs (factor graph and residual GP), loaded from ``params/belief.yaml``.

All sigmas are in sensor units (the light model's intensity units: ``P = 100`` at 1 m), all
lengths in metres. The YAML file documents why each default was chosen.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

import yaml

MODES = ("paper", "exact")
#: residual GP: beyond this many free cells the n x n posterior covariance is never formed
#: (``residual_gp``'s module docstring; ``core.footprint`` sizes missions by it)
GP_FULL_COVARIANCE_CELLS = 2000


class BeliefError(ValueError):
    """Input a belief cannot use: a bad measurement, cell, predicted map or parameter."""


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise BeliefError(f"belief parameter {name} must be a positive finite number, got {value!r}")


@dataclass(frozen=True)
class FactorGraphParams:
    """Sigmas of the factor-graph belief (see params/belief.yaml for the reasoning)."""

    measurement_sigma: float = 1.0        # sensor noise std (the simulator's)
    analytical_relative: float = 0.2      # analytical factor sigma = relative * |prediction| + floor
    analytical_floor: float = 1.0
    link_floor: float = 1.0               # link sigma = floor + rate * centre distance
    link_rate: float = 20.0               # units per metre, links between v_s (model error)
    unknown_link_rate: float = 200.0      # units per metre, links between v_u (unknown light)
    link_to_prediction: bool = True       # v_s links constrain v_s - prediction (else v_s itself)
    unknown_prior_mean: float = 0.0
    unknown_prior_sigma: float = 1.0e3    # weak; keeps the information matrix non-singular
    mode: str = "paper"                   # "paper": unary previous-configuration factors;
                                          # "exact": keep the joint v_u posterior
    dense_limit: int = 4000               # above this many variables, use sparse solves
    kalman_mean_above: int = 2000         # dense path above this many variables: Kalman means

    def __post_init__(self) -> None:
        for name in ("measurement_sigma", "analytical_floor", "link_floor", "unknown_prior_sigma"):
            _positive(name, getattr(self, name))
        for name in ("analytical_relative", "link_rate", "unknown_link_rate"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise BeliefError(f"belief parameter {name} must be >= 0, got {value!r}")
        for name in ("dense_limit", "kalman_mean_above"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise BeliefError(f"belief parameter {name} must be an integer >= 0, got {value!r}")
        if self.mode not in MODES:
            raise BeliefError(f"belief mode must be one of {MODES}, got {self.mode!r}")

    def analytical_sigma(self, predicted):
        return self.analytical_relative * abs(predicted) + self.analytical_floor

    def link_sigma(self, distance, unknown: bool = False):
        """Sigma of a link between v_s variables, or between v_u variables if ``unknown``."""
        rate = self.unknown_link_rate if unknown else self.link_rate
        return self.link_floor + rate * distance


@dataclass(frozen=True)
class GPParams:
    """Hyperparameters of the residual-GP baseline (squared-exponential kernel + noise)."""

    lengthscale: float = 0.7              # metres (two cells)
    signal_sigma: float = 20.0            # prior std of the residual, units
    noise_sigma: float = 1.0              # observation noise std, units
    fit_hyperparameters: bool = False     # experiments use the fixed defaults

    def __post_init__(self) -> None:
        for name in ("lengthscale", "signal_sigma", "noise_sigma"):
            _positive(name, getattr(self, name))


def _build(cls, section: dict | None):
    section = dict(section or {})
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(section) - known)
    if unknown:
        raise BeliefError(f"unknown {cls.__name__} keys {unknown}; known: {sorted(known)}")
    return cls(**section)


def load_belief_params(path: str | Path) -> tuple[FactorGraphParams, GPParams]:
    """Read the ``factor_graph`` and ``residual_gp`` sections of a belief YAML file."""
    data = yaml.safe_load(Path(path).read_text()) or {}
    return _build(FactorGraphParams, data.get("factor_graph")), _build(GPParams, data.get("residual_gp"))
