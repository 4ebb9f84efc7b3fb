"""JSON on the wire: one typed decoder per type, built once.

A payload that does not fit its type becomes an :class:`~.common.Error` that
says what and where (``Expected `int`, got `str` - at `$.priority```).
"""

from __future__ import annotations

from functools import cache
from typing import Any, TypeVar

import msgspec

from .common import Error

T = TypeVar("T")
_encoder = msgspec.json.Encoder()


def encode(obj: Any) -> bytes:
    return _encoder.encode(obj)


@cache
def _decoder(kind: Any) -> msgspec.json.Decoder:
    return msgspec.json.Decoder(kind)


class DecodeError(ValueError):
    def __init__(self, error: Error) -> None:
        self.error = error
        super().__init__(f"{error.detail} ({error.where})" if error.where else error.detail)


# msgspec's message quotes the bad value (an unknown tag, say); a huge one must not
# make the error itself too long for an Error's Text (2000 characters) to decode.
_MAX_TEXT = 500


def _short(text: str) -> str:
    return text if len(text) <= _MAX_TEXT else f"{text[:_MAX_TEXT]}... ({len(text)} characters)"


def decode(data: bytes | bytearray | memoryview | str, kind: type[T]) -> T:
    """Decode JSON into ``kind``; raise :class:`DecodeError` naming the fault."""
    try:
        return _decoder(kind).decode(data)
    except msgspec.ValidationError as exc:
        detail, _, path = str(exc).partition(" - at `")
        error = Error(code="invalid_field", detail=_short(detail), where=_short(path.rstrip("`")))
        raise DecodeError(error) from None
    except msgspec.DecodeError as exc:
        raise DecodeError(Error(code="malformed_json", detail=_short(str(exc)))) from None
