"""Field calibration of the light model: intensity constant A (and reflectivity R) from readings.

The model (paper IV-A, one reflection) for a reading taken ``d`` metres from a light of
brightness ``b``, optionally with a mirror path of length ``d_r`` off a surface of reflectivity R:

    reading = A * b * (1 / max(d, clip)^2 + R / max(d_r, clip)^2) + c

``c`` is the ambient light at calibration time (windows, the ceiling). The model is linear in
(A, A*R, c), so the fit is an exact weighted least-squares solve; the weights are 1/reading
(relative errors: a lux sensor's noise grows with the signal). R is (A*R)/A. The authors'
field calibration found A = 3070.811 sensor units at 1 m and R around 0.61-0.65.

CSV input (header row required; extra columns ignored):
    distance_m, reading [, brightness] [, reflected_distance_m]
``brightness`` defaults to 1 (fixed-brightness lights); an empty ``reflected_distance_m``
means the reading has no reflected path.
"""
from __future__ import annotations

import csv
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lightplace_ros.core.light.scenario import CLIP_DISTANCE


class CalibrationError(ValueError):
    """Readings that cannot be fitted (the message says why)."""


@dataclass(frozen=True)
class Readings:
    distance: np.ndarray
    reading: np.ndarray
    brightness: np.ndarray
    reflected_distance: np.ndarray   # NaN where a reading has no reflected path

    def __post_init__(self) -> None:
        n = self.distance.size
        for name in ("reading", "brightness", "reflected_distance"):
            if getattr(self, name).shape != (n,):
                raise CalibrationError(f"{name} has {getattr(self, name).size} values, expected {n}")
        if n == 0:
            raise CalibrationError("no readings")
        if not (np.all(np.isfinite(self.distance)) and np.all(self.distance > 0)):
            raise CalibrationError("every distance must be a positive number of metres")
        if not np.all(np.isfinite(self.reading)) or np.any(self.reading < 0):
            raise CalibrationError("every reading must be a finite, non-negative number")
        if not (np.all(self.brightness > 0) and np.all(self.brightness <= 1)):
            raise CalibrationError("every brightness must be in (0, 1]")


@dataclass(frozen=True)
class Calibration:
    intensity_constant: float            # A, sensor units at 1 m from a light at brightness 1
    reflectivity: float | None           # R, None when no reading had a reflected path
    background: float                    # c, sensor units
    n_readings: int
    relative_rms_residual: float         # rms of (fit - reading) / reading

    def summary(self) -> str:
        refl = "not fitted (no reflected_distance_m)" if self.reflectivity is None \
            else f"{self.reflectivity:.3f}"
        return (f"intensity constant A = {self.intensity_constant:.3f} sensor units at 1 m\n"
                f"reflectivity R = {refl}\nambient background c = {self.background:.2f}\n"
                f"{self.n_readings} readings, relative rms residual "
                f"{100 * self.relative_rms_residual:.2f} %")


def load_readings(path: str | Path) -> Readings:
    """Read the calibration CSV (see the module doc)."""
    path = Path(path)
    try:
        # utf-8-sig: a spreadsheet's byte-order mark is no part of the first column's name;
        # "distance_m, reading" (a space after the comma) names the same columns
        with path.open(newline="", encoding="utf-8-sig") as f:
            reader = csv.DictReader(f, skipinitialspace=True)
            reader.fieldnames = [name.strip() for name in reader.fieldnames or []]
            rows = list(reader)
    except OSError as exc:
        raise CalibrationError(f"{path}: {exc.strerror}") from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise CalibrationError(f"{path}: not a CSV text file ({exc})") from None
    if not rows:
        raise CalibrationError(f"{path}: no readings (a header row and one row per reading)")
    missing = {"distance_m", "reading"} - set(rows[0])
    if missing:
        raise CalibrationError(f"{path}: missing column(s) {sorted(missing)}; "
                               f"columns are distance_m, reading[, brightness, reflected_distance_m]")

    def number(row, key, line, default=None):
        text = (row.get(key) or "").strip()
        if not text:
            if default is None:
                raise CalibrationError(f"{path}:{line}: {key} is empty")
            return default
        try:
            return float(text)
        except ValueError:
            raise CalibrationError(f"{path}:{line}: {key} {text!r} is not a number") from None

    cols = [[], [], [], []]
    for line, row in enumerate(rows, start=2):
        cols[0].append(number(row, "distance_m", line))
        cols[1].append(number(row, "reading", line))
        cols[2].append(number(row, "brightness", line, 1.0))
        cols[3].append(number(row, "reflected_distance_m", line, math.nan))
    try:
        return Readings(*(np.array(c, dtype=float) for c in cols))
    except CalibrationError as exc:
        raise CalibrationError(f"{path}: {exc}") from None


def fit(readings: Readings, clip: float = CLIP_DISTANCE, fit_background: bool = True) -> Calibration:
    """Weighted least squares for (A, A*R, c); see the module doc."""
    b = readings.brightness
    direct = b / np.maximum(readings.distance, clip) ** 2
    has_reflection = np.isfinite(readings.reflected_distance)
    reflected = np.where(has_reflection,
                         b / np.maximum(np.nan_to_num(readings.reflected_distance, nan=1.0), clip) ** 2,
                         0.0)
    columns = [direct]
    if has_reflection.any():
        columns.append(reflected)
    if fit_background:
        columns.append(np.ones_like(direct))
    X = np.column_stack(columns)
    if readings.distance.size < X.shape[1]:
        raise CalibrationError(f"{readings.distance.size} readings cannot fit {X.shape[1]} unknowns")
    if np.linalg.matrix_rank(X) < X.shape[1]:
        raise CalibrationError("the readings do not determine the fit: take readings at several "
                               "different distances (and reflected path lengths)")
    w = 1.0 / np.maximum(readings.reading, 1e-6 * max(readings.reading.max(), 1e-12))
    coef, *_ = np.linalg.lstsq(X * w[:, None], readings.reading * w, rcond=None)
    A = float(coef[0])
    if not A > 0:
        raise CalibrationError(f"fitted intensity constant {A:.3g} is not positive: readings do "
                               "not fall off with distance as 1/d^2")
    reflectivity = float(coef[1] / A) if has_reflection.any() else None
    background = float(coef[-1]) if fit_background else 0.0
    residual = (X @ coef - readings.reading) * w
    return Calibration(A, reflectivity, background, int(readings.distance.size),
                       float(np.sqrt(np.mean(residual ** 2))))


def synthetic_readings(A: float, reflectivity: float, background: float, distances,
                       reflected_distances, rng: np.random.Generator, relative_noise: float = 0.02,
                       clip: float = CLIP_DISTANCE) -> Readings:
    """Readings from the model with multiplicative noise (for tests and a dry run)."""
    d = np.asarray(distances, dtype=float)
    dr = np.asarray(reflected_distances, dtype=float)
    clean = A * (1 / np.maximum(d, clip) ** 2
                 + np.where(np.isfinite(dr), reflectivity / np.maximum(np.nan_to_num(dr, nan=1.0), clip) ** 2, 0.0)) + background
    noisy = clean * (1.0 + relative_noise * rng.standard_normal(d.size))
    return Readings(d, np.maximum(noisy, 0.0), np.ones_like(d), dr)


def update_params_text(text: str, values: dict[str, float | str]) -> str:
    """Set ``key: value`` lines in a YAML text in place, keeping comments and layout (numbers
    rounded to 4 decimals, strings double-quoted).

    Raises CalibrationError naming a key that has no line in the text."""
    for key, value in values.items():
        pattern = re.compile(rf"^(\s*{re.escape(key)}:[ \t]*)([^#\n]*?)([ \t]*#.*)?$", re.M)
        if not pattern.search(text):
            raise CalibrationError(f"no '{key}:' line to update")
        shown = json.dumps(value) if isinstance(value, str) else repr(round(float(value), 4))
        text = pattern.sub(lambda m: f"{m.group(1)}{shown}{m.group(3) or ''}", text, count=1)
    return text
