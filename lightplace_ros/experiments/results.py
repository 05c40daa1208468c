"""The results CSV: one row per finished mission, appended and flushed as each run finishes.

A row holds every setting (so a run is identified by its settings alone: ``run_key``), the final
RMSE, the per-step RMSE and placement steps (JSON in a cell), the reference points of its
scenario and the metrics against them (``core/evaluation.py``), and timings. Loading tolerates a
file cut off mid-row by a kill: an unterminated last line is dropped (that run runs again).
Settings added after results were first recorded (``ADDED_SETTINGS``) enter the key only when
they differ from their default, and a file without their column reads as the default: older
files (e.g. docs/results/runs.csv) keep their keys and can still be reported and resumed.
"""
from __future__ import annotations

import csv
import json
import os
import socket
import time
from dataclasses import asdict, fields
from pathlib import Path

from lightplace_ros.core.evaluation import CHECKPOINT_STEPS, ReferencePoints, run_metrics
from lightplace_ros.core.mission import MissionResult, MissionSettings

SETTING_FIELDS = tuple(f.name for f in fields(MissionSettings))
ADDED_SETTINGS = ("fixed_brightness", "max_reconfigurations",
                  "min_steps_between_reconfigurations")
_DEFAULTS = asdict(MissionSettings())
#: reference points of the run's scenario, and the scalar metrics against them
REFERENCE_COLUMNS = ("all_off", "floor", "oracle", "unknown_above_desired")
METRIC_COLUMNS = tuple(f"rmse_step_{s}" for s in CHECKPOINT_STEPS) + (
    "mean_rmse", "gap_closed", "regret", "mean_gap_closed", "mean_regret")
COLUMNS = ("key",) + SETTING_FIELDS + (
    "final_rmse", "n_placements", "placement_steps", "rmse_per_step") + REFERENCE_COLUMNS + (
    METRIC_COLUMNS) + ("wall_seconds", "placement_seconds", "component_seconds", "finished_at",
                       "host", "pid")
JSON_COLUMNS = ("placement_steps", "rmse_per_step", "component_seconds")


def run_key(settings: MissionSettings) -> str:
    """A stable text key of a mission's settings (floats in repr, so 10 and 10.0 agree)."""
    d = asdict(settings)
    return "|".join(f"{name}={_canonical(d[name])}" for name in SETTING_FIELDS
                    if name not in ADDED_SETTINGS or d[name] != _DEFAULTS[name])


def _canonical(value) -> str:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return repr(float(value))
    return str(value)


def settings_from_row(row: dict) -> MissionSettings:
    kwargs = {}
    for f in fields(MissionSettings):
        raw = row.get(f.name) if f.name in ADDED_SETTINGS else row[f.name]
        if raw is None:
            continue   # a file from before this setting existed: the default
        kwargs[f.name] = type(f.default)(float(raw)) if isinstance(f.default, int) else (
            float(raw) if isinstance(f.default, float) else raw)
    return MissionSettings(**kwargs)


def result_row(result: MissionResult, refs: ReferencePoints) -> dict:
    """The CSV row of a finished mission, with its scenario's reference points ``refs``."""
    settings = MissionSettings(**result.settings)
    row = {"key": run_key(settings), **{k: result.settings[k] for k in SETTING_FIELDS}}
    metrics = run_metrics(result.rmse_per_step, result.placement_steps, refs)
    # an undefined metric (None: core/evaluation.why_undefined) is NaN in the CSV
    row.update({k: float("nan") if metrics.get(k) is None else metrics[k] for k in METRIC_COLUMNS})
    row.update(refs.to_dict())
    row.update(final_rmse=result.final_rmse, n_placements=len(result.placement_steps),
               placement_steps=result.placement_steps, rmse_per_step=result.rmse_per_step,
               wall_seconds=round(result.wall_seconds, 3),
               placement_seconds=round(result.component_seconds.get("placement", 0.0), 3),
               component_seconds={k: round(v, 3) for k, v in result.component_seconds.items()},
               finished_at=time.strftime("%Y-%m-%dT%H:%M:%S"), host=socket.gethostname(),
               pid=os.getpid())
    return row


def _encode(row: dict) -> dict:
    return {k: json.dumps(row[k]) if k in JSON_COLUMNS else row[k] for k in COLUMNS}


def _decode(row: dict) -> dict:
    out = dict(row)
    for k in JSON_COLUMNS:
        out[k] = json.loads(row[k])
    for k in ("final_rmse",) + REFERENCE_COLUMNS + METRIC_COLUMNS:
        out[k] = float(row[k])
    out["n_placements"] = int(row["n_placements"])
    out["wall_seconds"] = float(row["wall_seconds"])
    out["placement_seconds"] = float(row["placement_seconds"])
    out["settings"] = settings_from_row(row)
    return out


class ResultsFile:
    """Append-only CSV of finished runs at ``path`` (created with a header when missing)."""

    def __init__(self, path):
        self.path = Path(path)

    def _repair(self) -> None:
        """Drop an unterminated last line (a row cut off by a kill)."""
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        if data and not data.endswith(b"\n"):
            cut = data.rfind(b"\n") + 1
            with open(self.path, "r+b") as fh:
                fh.truncate(cut)

    def load(self) -> dict[str, dict]:
        """Finished runs by key (decoded rows); unreadable rows are ignored (they run again)."""
        self._repair()
        rows: dict[str, dict] = {}
        if not self.path.exists() or self.path.stat().st_size == 0:
            return rows
        # a byte that is not UTF-8 (a binary file in place of runs.csv) spoils only its row
        with open(self.path, newline="", encoding="utf-8", errors="replace") as fh:
            for raw in csv.DictReader(fh):
                try:
                    row = _decode(raw)
                except (KeyError, TypeError, ValueError):
                    continue
                if row["key"] == run_key(row["settings"]):
                    rows[row["key"]] = row
        return rows

    def _header(self) -> list[str]:
        with open(self.path, newline="", encoding="utf-8", errors="replace") as fh:
            return next(csv.reader(fh), [])

    def append(self, row: dict) -> None:
        """Write one row and flush it to disk before returning."""
        self._repair()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        new = not self.path.exists() or self.path.stat().st_size == 0
        columns = COLUMNS if new else self._header()
        lost = [c for c in COLUMNS if c not in columns]
        if any(c not in ADDED_SETTINGS or row[c] != _DEFAULTS[c] for c in lost):
            raise ValueError(f"{self.path} has no column for {', '.join(lost)}; write these "
                             "runs to a new --out directory")
        with open(self.path, "a", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=columns, extrasaction="ignore")
            if new:
                writer.writeheader()
            writer.writerow(_encode(row))
            fh.flush()
            os.fsync(fh.fileno())
