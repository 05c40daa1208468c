"""Decode CDR payloads with the definitions embedded in the bag (mcap_ros2, no rclpy).

Part of the bag's damage boundary (with ``reader``): a missing or unparsable definition and a
payload that does not decode are a BagError naming the bag, the type and what is wrong.
"""
from __future__ import annotations

import contextlib
import io
from pathlib import Path

from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

from lightplace_ros.bag.reader import BagError


class Decoder:
    """``decode(type_name, data)`` -> a message object with the fields as attributes."""

    def __init__(self, schemas: dict[str, str], path: str | Path = "the bag"):
        self._schemas = schemas
        self._path = path
        self._factory = DecoderFactory()
        self._decoders: dict = {}

    def decode(self, type_name: str, data: bytes):
        if type_name not in self._decoders:
            if not self._schemas.get(type_name):
                raise BagError(f"bag {self._path}: no message definition (schema) for "
                               f"{type_name or 'a channel without a schema'}")
            schema = Schema(id=len(self._decoders) + 1, name=type_name, encoding="ros2msg",
                            data=self._schemas[type_name].encode("utf-8"))
            try:   # the parser prints its own line for a bad definition: the BagError says it
                with contextlib.redirect_stderr(io.StringIO()):
                    self._decoders[type_name] = self._factory.decoder_for("cdr", schema)
            except Exception as exc:  # noqa: BLE001 - any damaged definition, as one line
                raise BagError(f"bag {self._path}: the definition of {type_name} is damaged: "
                               f"{_first_line(exc)}") from None
        try:
            return self._decoders[type_name](data)
        except Exception as exc:  # noqa: BLE001 - any damaged payload, as one line
            raise BagError(f"bag {self._path}: a {type_name} message does not decode "
                           f"({len(data)} bytes): {_first_line(exc)}") from None


def _first_line(exc: Exception) -> str:
    return f"{type(exc).__name__}: {(str(exc).splitlines() or [''])[0]}"
