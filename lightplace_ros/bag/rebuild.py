"""Rebuild the belief offline from a bag's configurations and measurements and compare it with
the beliefs the belief node recorded (same code path as ``nodes/belief_node.py``)."""
from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import numpy as np

from lightplace_ros.bag.decode import decode_all
from lightplace_ros.bag.reader import BagContents, BagError, read_messages

MISSION = "lightplace_mission"


def mission_settings(metadata: dict[str, dict[str, str]], overrides: dict | None = None):
    """MissionSettings from the bag's ``lightplace_mission`` record (plus ``overrides``)."""
    from lightplace_ros.core.mission import MissionSettings
    record = dict(metadata.get(MISSION, {}))
    record.update({k: str(v) for k, v in (overrides or {}).items() if v is not None})
    if not record:
        raise BagError("the bag has no mission settings (record it with `lightplace graph "
                       "--record`, or give --level/--env-seed/--seed/--model)")
    values = {}
    for f in fields(MissionSettings):
        if f.name in record:
            default = getattr(MissionSettings, f.name)
            text = record[f.name]
            if isinstance(default, (int, float)) and not isinstance(default, bool):
                try:
                    values[f.name] = type(default)(float(text))
                except (ValueError, OverflowError):
                    raise BagError(f"the bag's mission settings ({MISSION}): {f.name} {text!r} "
                                   "is not a number") from None
            else:
                values[f.name] = text
    settings = MissionSettings(**values)
    try:
        settings.validate()
    except ValueError as exc:
        raise BagError(f"the bag's mission settings ({MISSION}) cannot run: {exc}") from None
    return settings


def rebuild(path: str | Path, overrides: dict | None = None, allow_truncated: bool = False) -> dict:
    """Replay the recorded events through a fresh belief; return max |mean|/|std| differences
    against the recorded beliefs of the same (step, config_id), and how many were compared."""
    contents = BagContents()
    wanted = ("/light_configuration", "/measurement", "/belief")
    messages = sorted(read_messages(path, topics=wanted, allow_truncated=allow_truncated,
                                    contents=contents), key=lambda m: m.log_time_ns)
    # after the bag is read: a damaged one fails before seconds of imports
    from lightplace_ros.core.belief.event_order import EventSequencer
    from lightplace_ros.core.light.lighting import LightConfiguration
    from lightplace_ros.core.light.scenario import make_scenario
    from lightplace_ros.core.mission import make_belief

    try:
        settings = mission_settings(contents.metadata, overrides)
    except BagError as exc:
        raise BagError(f"bag {path}: {exc}") from None
    decoded = decode_all(path, contents, messages)
    scenario = make_scenario(settings.level, settings.env_seed, settings.seed,
                             settings.regime)
    world = scenario.world
    belief = make_belief(settings.model, world)
    prediction = scenario.prediction_model()
    points = world.cell_centres[world.free_cells]
    sequencer = EventSequencer()
    recorded, measured_cells = {}, set()
    for m, msg in decoded:
        if m.topic == "/light_configuration":
            sequencer.add_configuration(msg.config_id, msg.step, msg)
        elif m.topic == "/measurement":
            if msg.step > settings.steps:
                continue   # a field run's final survey: not part of the belief
            sequencer.add_measurement(msg.step, msg.config_id, msg)
            measured_cells.add(msg.cell)
        else:
            recorded[(msg.step, msg.config_id)] = msg
    _check_world_matches(settings, world, recorded.values(), measured_cells)
    step, config_id = 0, -1
    diffs_mean, diffs_std, compared, missing = [], [], 0, 0
    for kind, msg in sequencer.ready():
        if kind == "configuration":
            configuration = LightConfiguration(
                positions=np.array([[p.x, p.y] for p in msg.positions], dtype=float).reshape(-1, 2),
                brightness=np.array(msg.brightness, dtype=float))
            belief.set_configuration(msg.config_id, prediction.intensity(configuration, points))
            config_id = msg.config_id
        else:
            belief.add_measurement(msg.cell, msg.value)
            step = msg.step
        ref = recorded.get((step, config_id))
        if ref is None:
            missing += 1
            continue
        compared += 1
        diffs_mean.append(float(np.max(np.abs(np.asarray(ref.mean) - belief.mean()))))
        diffs_std.append(float(np.max(np.abs(np.asarray(ref.std) - belief.std()))))
    return {"settings": settings, "compared": compared, "recorded": len(recorded),
            "missing": missing, "max_mean_diff": max(diffs_mean, default=float("nan")),
            "max_std_diff": max(diffs_std, default=float("nan")), "final_step": step,
            "final_config_id": config_id}


def _check_world_matches(settings, world, beliefs, cells) -> None:
    """BagError unless the recorded beliefs and measurements fit the world of ``settings``
    (an override such as ``--level B`` on a level-A bag would otherwise fail in numpy)."""
    n_free = world.free_cells.size
    sizes = {len(b.mean) for b in beliefs}
    where = f"level {settings.level} (env {settings.env_seed})"
    if sizes - {n_free}:
        raise BagError(f"the recorded beliefs cover {sorted(sizes)[0]} cells but {where} has "
                       f"{n_free} free cells: the mission settings do not match the bag")
    outside = sorted(c for c in cells if not (0 <= c < world.n_cells and world.free_mask[c]))
    if outside:
        raise BagError(f"measured cell {outside[0]} is not a free cell of {where}: the mission "
                       "settings do not match the bag")
