"""What rosbag2's MCAP storage puts in schemas and channel metadata (Jazzy).

- schema name ``pkg/msg/Type``, encoding ``ros2msg``, data = the type's .msg text, then each
  dependency depth-first and once, as ``"\\n" + "=" * 80 + "\\nMSG: pkg/Type\\n" + text``;
- channel metadata ``offered_qos_profiles`` (YAML list, rosbag2 metadata version 9 style) and
  ``topic_type_hash`` (``RIHS01_...`` from ``share/<pkg>/msg/<Type>.json``).
"""
from __future__ import annotations

import json
import re
import sys
from functools import lru_cache
from pathlib import Path

SEPARATOR = "=" * 80
PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
              "int32", "uint32", "int64", "uint64", "string", "wstring"}
_FIELD = re.compile(r"^\s*([A-Za-z0-9_/]+)(?:<=\d+)?(?:\[[^\]]*\])?\s+[A-Za-z_]")


def share_dirs() -> list[Path]:
    """Where interface packages' share/ folders are: this interpreter's prefix, then AMENT_PREFIX_PATH."""
    import os
    dirs = [Path(sys.prefix) / "share"]
    dirs += [Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return dirs


def _split(type_name: str) -> tuple[str, str]:
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise ValueError(f"not a message type name: {type_name!r} (want pkg/msg/Type)")


def normalize(type_name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type``."""
    pkg, name = _split(type_name)
    return f"{pkg}/msg/{name}"


def _interface_file(type_name: str, suffix: str) -> Path:
    pkg, name = _split(type_name)
    for share in share_dirs():
        path = share / pkg / "msg" / f"{name}{suffix}"
        if path.is_file():
            return path
    raise FileNotFoundError(f"no {pkg}/msg/{name}{suffix} under {[str(d) for d in share_dirs()]}")


@lru_cache(maxsize=None)
def msg_text(type_name: str) -> str:
    return _interface_file(type_name, ".msg").read_text(encoding="utf-8")


def _dependencies(type_name: str) -> list[str]:
    """Field types of ``type_name`` that are messages, as ``pkg/Type``, in field order."""
    pkg, _ = _split(type_name)
    deps = []
    for line in msg_text(type_name).splitlines():
        line = line.split("#", 1)[0]
        match = _FIELD.match(line)
        if not match:
            continue
        base = match.group(1)
        if base in PRIMITIVES:
            continue
        if base == "Header":
            base = "std_msgs/Header"
        elif "/" not in base:
            base = f"{pkg}/{base}"
        deps.append(base)
    return deps


@lru_cache(maxsize=None)
def schema_text(type_name: str) -> str:
    """The full ros2msg definition rosbag2 embeds: the type, then its dependencies depth-first."""
    seen: set[str] = set()
    order: list[str] = []

    def visit(name: str) -> None:
        for dep in _dependencies(name):
            key = "/".join(_split(dep))
            if key not in seen:
                seen.add(key)
                order.append(key)
                visit(key)

    visit(type_name)
    text = msg_text(type_name)
    for dep in order:
        text += f"\n{SEPARATOR}\nMSG: {dep}\n{msg_text(dep)}"
    return text


@lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    data = json.loads(_interface_file(type_name, ".json").read_text(encoding="utf-8"))
    wanted = normalize(type_name)
    for entry in data.get("type_hashes", []):
        if entry.get("type_name") == wanted:
            return entry["hash_string"]
    raise ValueError(f"no type hash for {wanted}")


# --- QoS as rosbag2 (metadata version 9) writes it ------------------------------------------
_INFINITE_NS = 9223372036854775807


def _duration(ns: int) -> str:
    ns = _INFINITE_NS if ns <= 0 or ns >= _INFINITE_NS else int(ns)
    return f"\n    sec: {ns // 1_000_000_000}\n    nsec: {ns % 1_000_000_000}"


def qos_yaml(profiles: list[dict]) -> str:
    """``offered_qos_profiles``: one YAML list item per publisher. Each profile is a dict with
    history, depth, reliability, durability, liveliness (policy names as rmw spells them:
    keep_last, reliable, transient_local, automatic, ...) and deadline_ns, lifespan_ns,
    liveliness_lease_duration_ns (0 = infinite)."""
    items = []
    for p in profiles:
        items.append(
            f"- history: {p.get('history', 'keep_last')}\n"
            f"  depth: {int(p.get('depth', 0))}\n"
            f"  reliability: {p.get('reliability', 'reliable')}\n"
            f"  durability: {p.get('durability', 'volatile')}\n"
            f"  deadline:{_duration(p.get('deadline_ns', 0))}\n"
            f"  lifespan:{_duration(p.get('lifespan_ns', 0))}\n"
            f"  liveliness: {p.get('liveliness', 'automatic')}\n"
            f"  liveliness_lease_duration:{_duration(p.get('liveliness_lease_duration_ns', 0))}\n"
            f"  avoid_ros_namespace_conventions: false")
    return "\n".join(items) if items else "[]"


def parse_qos_yaml(text: str) -> list[dict]:
    """The profiles of ``offered_qos_profiles`` (integers of older rosbag2 versions mapped to names)."""
    import yaml
    names = {"history": {1: "keep_last", 2: "keep_all"}, "reliability": {1: "reliable", 2: "best_effort"},
             "durability": {1: "transient_local", 2: "volatile"}}
    out = []
    for p in yaml.safe_load(text or "[]") or []:
        p = dict(p)
        for key, table in names.items():
            if isinstance(p.get(key), int):
                p[key] = table.get(p[key], "system_default")
        out.append(p)
    return out


def installed(type_name: str) -> bool:
    """Whether this install has the Python message class of ``type_name`` (pkg/msg/Type)."""
    import importlib
    try:
        pkg, name = _split(type_name)
        return hasattr(importlib.import_module(f"{pkg}.msg"), name)
    except (ImportError, ValueError):
        return False


def same_layout(type_name: str, recorded: str) -> bool:
    """Whether a bag's embedded definition of ``type_name`` (its first section) declares the
    fields this install's does, comments and spacing aside: payloads of another layout would be
    misread by this install's message classes (a bag from before a message changed)."""
    return _field_lines(recorded.split(f"\n{SEPARATOR}\n", 1)[0]) == _field_lines(msg_text(type_name))


def _field_lines(text: str) -> list[str]:
    lines = (" ".join(line.split("#", 1)[0].split()) for line in text.splitlines())
    return [line for line in lines if line]
