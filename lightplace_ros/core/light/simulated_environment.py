"""The simulated truth a mission measures (the sim node's and the rehearsal's stand-in
sensor's), and the plain-data form of a light configuration, apart from the mission loop so
that the nodes that only simulate or record pay no belief, planner or placer import."""
from __future__ import annotations

import numpy as np

from lightplace_ros.core.light.lighting import LightConfiguration
from lightplace_ros.core.light.scenario import Scenario


def configuration_dict(configuration: LightConfiguration) -> dict:
    """A configuration as plain JSON data."""
    return {"positions": configuration.positions.tolist(),
            "brightness": configuration.brightness.tolist()}


def configuration_from_dict(data: dict) -> LightConfiguration:
    """The configuration ``configuration_dict`` wrote."""
    return LightConfiguration(positions=np.array(data["positions"], dtype=float),
                              brightness=np.array(data["brightness"], dtype=float))


def rmse(desired: np.ndarray, actual: np.ndarray) -> float:
    """Root mean square difference over free cells."""
    return float(np.sqrt(np.mean((np.asarray(desired) - np.asarray(actual)) ** 2)))


class SimulatedEnvironment:
    """The simulated truth: 5-reflection light of the configured lights + unknown light + noise."""

    def __init__(self, scenario: Scenario, noise_std: float, rng: np.random.Generator):
        self.scenario = scenario
        self.world = scenario.world
        self._truth = scenario.truth_model()
        self._points = scenario.world.cell_centres[scenario.world.free_cells]
        self._noise_std = float(noise_std)
        self._rng = rng
        self.configuration: LightConfiguration | None = None
        self._true_total: np.ndarray | None = None

    def apply_configuration(self, configuration: LightConfiguration) -> None:
        """Validate and apply a configuration (raises LightingError for an invalid one). Its
        true light is computed when first asked for (``true_total``), so the sim node can
        answer the request first and compute it while the belief and the planner work."""
        configuration.validate(self.world)
        self.configuration = configuration
        self._true_total = None

    @property
    def true_total(self) -> np.ndarray | None:
        """The true light at the free cells under the applied configuration (None before one)."""
        if self._true_total is None and self.configuration is not None:
            self._true_total = (self.scenario.unknown
                                + self._truth.intensity(self.configuration, self._points))
        return self._true_total

    def state(self) -> dict:
        """The noise stream's position and the applied configuration, as plain JSON data."""
        return {"rng": self._rng.bit_generator.state,
                "configuration": (None if self.configuration is None
                                  else configuration_dict(self.configuration))}

    def restore(self, state: dict) -> None:
        """Continue from a ``state()``: the same readings follow, bit for bit."""
        self._rng.bit_generator.state = state["rng"]
        if state["configuration"] is not None:
            self.apply_configuration(configuration_from_dict(state["configuration"]))

    def measure(self, cell: int) -> float:
        """One noisy reading of the total light at a free cell, never below 0 (a lux sensor's
        reading; the belief refuses a negative one): a cell a cut-off light model leaves dark
        (a large hall's corner) read 0 + noise and stopped a 150x150 baseline mission at step
        ~10. Every reading of a lit cell (all of the 13x13 levels') is unchanged."""
        true_value = self.true_total[self.world.free_index[self.world.require_free_cell(cell)]]
        return float(max(0.0, true_value + self._noise_std * self._rng.standard_normal()))

    def rmse(self) -> float:
        return rmse(self.scenario.desired, self.true_total)
