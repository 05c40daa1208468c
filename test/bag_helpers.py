"""Helpers for the bag tests: decode a bag with the independent readers into plain data."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np


def plain(obj):
    """A decoded message (rclpy, rosbags or mcap_ros2) as nested dicts/lists/numbers."""
    if isinstance(obj, np.ndarray):
        return [plain(x) for x in obj.tolist()]
    if isinstance(obj, (list, tuple)) or type(obj).__name__ == "array":
        return [plain(x) for x in obj]
    if isinstance(obj, (bytes, bytearray)):
        return list(obj)
    if isinstance(obj, (bool, int, float, str)) or obj is None:
        return obj
    if hasattr(obj, "get_fields_and_field_types"):
        types = obj.get_fields_and_field_types()
        # rclpy gives a scalar ``byte`` field (DiagnosticStatus.level) as 1-byte bytes, the
        # other readers as an int
        return {n: getattr(obj, n)[0] if t == "octet" else plain(getattr(obj, n))
                for n, t in types.items()}
    if dataclasses.is_dataclass(obj):
        names = [f.name for f in dataclasses.fields(obj)]
    else:
        names = [n for n in getattr(obj, "__slots__", ()) or vars(obj) if not n.startswith("_")]
    # ROS field names are lower case; rosbags also lists the constants (upper case)
    return {n: plain(getattr(obj, n)) for n in names if n != "__msgtype__" and not n.isupper()}


def read_with_rosbags(path: Path) -> list[tuple[str, dict]]:
    """(topic, fields) of every message, rosbags AnyReader with the embedded definitions registered."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    from mcap.reader import make_reader
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with open(path, "rb") as f:
        for schema in make_reader(f).get_summary().schemas.values():
            text = schema.data.decode()
            sections = text.split("\n" + "=" * 80 + "\nMSG: ")
            types = get_types_from_msg(sections[0], schema.name)
            for section in sections[1:]:
                name, _, body = section.partition("\n")
                pkg, typ = name.split("/")
                types.update(get_types_from_msg(body, f"{pkg}/msg/{typ}"))
            typestore.register(types)
    out = []
    with AnyReader([Path(path)], default_typestore=typestore) as reader:
        for conn, _, raw in reader.messages():
            out.append((conn.topic, plain(reader.deserialize(raw, conn.msgtype))))
    return out


def read_with_mcap_ros2(path: Path) -> list[tuple[str, dict]]:
    from mcap_ros2.reader import read_ros2_messages
    return [(m.channel.topic, plain(m.ros_msg)) for m in read_ros2_messages(str(path))]
