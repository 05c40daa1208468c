"""A bag summary: topics, types, counts, duration, mission steps and light configurations."""
from __future__ import annotations

from collections import Counter
from pathlib import Path

from lightplace_ros.bag.decode import read_decoded
from lightplace_ros.bag.reader import BagContents


def summarize(path: str | Path, allow_truncated: bool = False) -> dict:
    contents = BagContents()
    counts: Counter = Counter()
    first = last = None
    steps, configurations = [], []
    size = Path(path).stat().st_size if Path(path).exists() else 0
    # every message decoded (the damage boundary), not only the ones summarised
    for msg, decoded in read_decoded(path, allow_truncated=allow_truncated, contents=contents):
        counts[msg.topic] += 1
        first = msg.log_time_ns if first is None else min(first, msg.log_time_ns)
        last = msg.log_time_ns if last is None else max(last, msg.log_time_ns)
        if msg.topic == "/step_report":
            steps.append(decoded.step)
        elif msg.topic == "/light_configuration":
            configurations.append({"config_id": decoded.config_id, "step": decoded.step,
                                   "lights": len(decoded.brightness)})
    return {
        "path": str(path), "bytes": size, "complete": contents.complete,
        "topics": {t: {"type": contents.types[t], "count": counts[t]} for t in sorted(contents.types)},
        "messages": sum(counts.values()),
        "duration_s": 0.0 if first is None else (last - first) / 1e9,
        "start_ns": first, "steps": max(steps) if steps else None,
        "configurations": sorted(configurations, key=lambda c: c["config_id"]),
        "mission": contents.metadata.get("lightplace_mission"),
    }
