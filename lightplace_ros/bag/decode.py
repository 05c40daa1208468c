"""Decode CDR payloads with the definitions embedded in the bag (mcap_ros2, no rclpy)."""
from __future__ import annotations

from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory


class Decoder:
    """``decode(type_name, data)`` -> a message object with the fields as attributes."""

    def __init__(self, schemas: dict[str, str]):
        self._schemas = schemas
        self._factory = DecoderFactory()
        self._decoders: dict = {}

    def decode(self, type_name: str, data: bytes):
        if type_name not in self._decoders:
            schema = Schema(id=len(self._decoders) + 1, name=type_name, encoding="ros2msg",
                            data=self._schemas[type_name].encode("utf-8"))
            self._decoders[type_name] = self._factory.decoder_for("cdr", schema)
        return self._decoders[type_name](data)
