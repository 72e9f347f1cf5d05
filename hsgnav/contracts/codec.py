"""msgpack encoding of the wire messages, with validation at decode.

msgspec does the typed msgpack work (it is a well-kept library that validates while it
decodes and names the failing field, which we would otherwise hand-write); the bytes are
plain msgpack maps any msgpack reader can read (the golden tests check that with the
``msgpack`` package).
"""

from __future__ import annotations

import re
from typing import TypeVar

import msgspec

from hsgnav.contracts.messages import Message

M = TypeVar("M", bound=Message)

_encoder = msgspec.msgpack.Encoder()
_MISSING = re.compile(r"missing required field `([^`]+)`")
_decoders: dict[type, msgspec.msgpack.Decoder] = {}


class ContractError(ValueError):
    """A payload that is not a valid message of the expected type.

    ``field`` names the offending field (``pose.yaw_rad``) when it is known.
    """

    def __init__(self, type_name: str, problem: str, field: str | None = None) -> None:
        self.type_name = type_name
        self.problem = problem
        self.field = field
        where = f" at '{field}'" if field else ""
        super().__init__(f"invalid {type_name}{where}: {problem}")


def encode(message: Message) -> bytes:
    return _encoder.encode(message)


def _field_from_msgspec(text: str) -> str | None:
    # msgspec ends its messages with "- at `$.pose.yaw_rad`" (or "$.episode.goal_object_ids[0]").
    marker = "- at `$"
    if marker not in text:
        return None
    path = text.rsplit(marker, 1)[1].rstrip("`")
    return path.lstrip(".") or None


def decode(payload: bytes | bytearray | memoryview, message_type: type[M]) -> M:
    """Decode and validate ``payload`` as ``message_type`` or raise :class:`ContractError`."""
    decoder = _decoders.get(message_type)
    if decoder is None:
        decoder = _decoders[message_type] = msgspec.msgpack.Decoder(message_type)
    name = message_type.__name__
    try:
        message = decoder.decode(payload)
    except msgspec.ValidationError as exc:
        text = str(exc)
        field = _field_from_msgspec(text)
        missing = _MISSING.search(text)
        if missing:  # "Object missing required field `y_m`": name the field itself
            field = f"{field}.{missing.group(1)}" if field else missing.group(1)
        raise ContractError(name, text.split(" - at ")[0], field) from None
    except msgspec.DecodeError as exc:
        raise ContractError(name, f"not msgpack: {exc}") from None
    try:
        message.validate()
    except ValueError as exc:
        text = str(exc)
        field, _, problem = text.partition(": ")
        if problem and " " not in field:
            raise ContractError(name, problem, field) from None
        raise ContractError(name, text) from None
    return message
