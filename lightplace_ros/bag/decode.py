"""Decode CDR payloads with the definitions embedded in the bag (mcap_ros2, no rclpy).

Part of the bag's damage boundary (with ``reader``): a missing or unparsable definition and a
payload that does not decode are a BagError naming the bag, the message (its number in the
bag, topic, channel), the type and what is wrong. ``read_decoded`` is how every bag command
(replay, replay --rebuild-belief, bag-info) reads messages: all of the selected topics are read
and decoded before the command uses any, so a damaged bag fails before anything is published.
"""
from __future__ import annotations

import contextlib
import io
from pathlib import Path

from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

from lightplace_ros.bag.reader import BagContents, BagError, BagMessage, read_messages


class Decoder:
    """``decode(type_name, data)`` -> a message object with the fields as attributes."""

    def __init__(self, schemas: dict[str, str], path: str | Path = "the bag"):
        self._schemas = schemas
        self._path = path
        self._factory = DecoderFactory()
        self._decoders: dict = {}

    def decode(self, type_name: str, data: bytes, message: BagMessage | None = None):
        """The decoded payload; ``message`` (the record it came from) is named in an error."""
        where = f"{message.where()}: " if message is not None else ""
        if type_name not in self._decoders:
            if not self._schemas.get(type_name):
                raise BagError(f"{self._path}: {where}no message definition (schema) for "
                               f"{type_name or 'a channel without a schema'}")
            schema = Schema(id=len(self._decoders) + 1, name=type_name, encoding="ros2msg",
                            data=self._schemas[type_name].encode("utf-8"))
            try:   # the parser prints its own line for a bad definition: the BagError says it
                with contextlib.redirect_stderr(io.StringIO()):
                    self._decoders[type_name] = self._factory.decoder_for("cdr", schema)
            except Exception as exc:  # noqa: BLE001 - any damaged definition, as one line
                raise BagError(f"{self._path}: {where}the definition of {type_name} is "
                               f"damaged: {_first_line(exc)}") from None
        try:
            return self._decoders[type_name](data)
        except Exception as exc:  # noqa: BLE001 - any damaged payload, as one line
            raise BagError(f"{self._path}: {where}does not decode as {type_name} "
                           f"({len(data)} bytes): {_first_line(exc)}") from None


def read_decoded(path: str | Path, topics=None, allow_truncated: bool = False,
                 contents: BagContents | None = None) -> list[tuple[BagMessage, object]]:
    """Every message of ``topics`` (default: all) in file order, each with its payload decoded
    by the bag's own definitions; ``contents`` is filled as by ``read_messages``. The whole
    selection is read and decoded before this returns: a damaged message anywhere is a
    BagError before the caller acts on the first."""
    contents = contents if contents is not None else BagContents()
    messages = list(read_messages(path, topics=topics, allow_truncated=allow_truncated,
                                  contents=contents))
    return decode_all(path, contents, messages)


def decode_all(path: str | Path, contents: BagContents,
               messages: list[BagMessage]) -> list[tuple[BagMessage, object]]:
    """``messages`` of the bag at ``path`` (read into ``contents``), each with its payload
    decoded; BagError for the first that does not decode."""
    decoder = Decoder(contents.schemas, path)
    return [(m, decoder.decode(m.type_name, m.data, m)) for m in messages]


def _first_line(exc: Exception) -> str:
    return f"{type(exc).__name__}: {(str(exc).splitlines() or [''])[0]}"
