"""A bag summary: topics, types, counts, duration, mission steps and light configurations."""
from __future__ import annotations

from collections import Counter
from pathlib import Path

from lightplace_ros.bag.decode import Decoder
from lightplace_ros.bag.reader import BagContents, read_messages


def summarize(path: str | Path, allow_truncated: bool = False) -> dict:
    contents = BagContents()
    counts: Counter = Counter()
    first = last = None
    raw: dict[str, list[bytes]] = {"/step_report": [], "/light_configuration": []}
    size = Path(path).stat().st_size if Path(path).exists() else 0
    for msg in read_messages(path, allow_truncated=allow_truncated, contents=contents):
        counts[msg.topic] += 1
        first = msg.log_time_ns if first is None else min(first, msg.log_time_ns)
        last = msg.log_time_ns if last is None else max(last, msg.log_time_ns)
        if msg.topic in raw:
            raw[msg.topic].append(msg.data)
    decoder = Decoder(contents.schemas, path)
    steps = [decoder.decode(contents.types["/step_report"], d).step for d in raw["/step_report"]]
    configurations = []
    for data in raw["/light_configuration"]:
        m = decoder.decode(contents.types["/light_configuration"], data)
        configurations.append({"config_id": m.config_id, "step": m.step, "lights": len(m.brightness)})
    return {
        "path": str(path), "bytes": size, "complete": contents.complete,
        "topics": {t: {"type": contents.types[t], "count": counts[t]} for t in sorted(contents.types)},
        "messages": sum(counts.values()),
        "duration_s": 0.0 if first is None else (last - first) / 1e9,
        "start_ns": first, "steps": max(steps) if steps else None,
        "configurations": sorted(configurations, key=lambda c: c["config_id"]),
        "mission": contents.metadata.get("lightplace_mission"),
    }
