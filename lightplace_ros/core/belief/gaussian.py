"""The independent-Gaussian log-likelihood the belief and the trigger both score maps with,
apart from the factor graph so that reading it costs no gtsam import."""
from __future__ import annotations

import numpy as np


def gaussian_log_likelihood(values: np.ndarray, mean: np.ndarray, std: np.ndarray) -> float:
    """sum_x log N(values_x | mean_x, std_x): independent Gaussians per cell."""
    var = std * std
    return float(-0.5 * np.sum((values - mean) ** 2 / var + np.log(2.0 * np.pi * var)))
