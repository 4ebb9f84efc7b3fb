"""JSON on the wire: one typed decoder per type, built once.

A payload that does not fit its type becomes an :class:`~.common.Error` that
says what and where (``Expected `int`, got `str` - at `$.priority```).
Decoding is total: whatever the bytes (not JSON, not UTF-8, nested a hundred
thousand deep, too big for memory), :func:`decode` returns the value or raises
:class:`DecodeError`, never anything else, so no input can escape a peer.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from types import UnionType
from typing import Any, TypeVar, overload

import msgspec

from .common import Error, OpportuneError
from .names import CHUNK_PATTERN, NAME_PATTERN

T = TypeVar("T")
_encoder = msgspec.json.Encoder()


def encode(obj: Any) -> bytes:
    return _encoder.encode(obj)


@cache
def _decoder(kind: Any) -> msgspec.json.Decoder[Any]:
    return msgspec.json.Decoder(kind)


class DecodeError(OpportuneError, ValueError):
    def __init__(self, error: Error) -> None:
        self.error = error
        super().__init__(f"{error.detail} ({error.where})" if error.where else error.detail)


# msgspec's message quotes the bad value (an unknown tag, say); a huge one must not
# make the error itself too long for an Error's Text (2000 characters) to decode.
_MAX_TEXT = 500


def _short(text: str) -> str:
    return text if len(text) <= _MAX_TEXT else f"{text[:_MAX_TEXT]}... ({len(text)} characters)"


# A name's pattern said in words: msgspec's regular expression means nothing to most readers.
_NAMES = {
    f"Expected `str` matching regex {NAME_PATTERN!r}": "Expected a name: letters, digits or _ . : - (no spaces)",
    f"Expected `str` matching regex {CHUNK_PATTERN!r}": "Expected a name: letters, digits or _ . - (no spaces)",
}


def validation_place(exc: msgspec.ValidationError) -> tuple[str, str]:
    """msgspec's message split into what and where, the where a JSON path (``$.request.priority``).

    An unknown field is named in the path itself (``$.request.prority``), not only in the text."""
    detail, _, path = str(exc).partition(" - at `")
    path = path.rstrip("`") or "$"
    detail = _NAMES.get(detail, detail)
    if detail.startswith("Object contains unknown field `"):
        path = f"{path}.{detail.removeprefix('Object contains unknown field `').rstrip('`')}"
    return detail, path


Payload = bytes | bytearray | memoryview | str

# Earlier forms of a type still read, for one version (a deprecation): type -> reader.
_LEGACY: dict[Any, Callable[[Payload], Any]] = {}


def legacy(kind: Any, reader: Callable[[Payload], Any]) -> None:
    """Read an earlier form of ``kind`` too: ``reader`` is tried when a payload is not a
    ``kind`` (and raises :class:`DecodeError` when it is not the earlier form either, the
    error then reported being ``kind``'s own)."""
    _LEGACY[kind] = reader


@overload
def decode(data: Payload, kind: type[T]) -> T: ...


@overload
def decode(data: Payload, kind: UnionType) -> Any: ...


def decode(data: Payload, kind: Any) -> Any:
    """Decode JSON into ``kind`` (a type, or a tagged union of them); raise
    :class:`DecodeError` naming the fault."""
    try:
        return _decoder(kind).decode(data)
    except msgspec.ValidationError as exc:
        detail, path = validation_place(exc)
        error = Error(code="invalid_field", detail=_short(detail), where=_short(path))
    except msgspec.DecodeError as exc:
        error = Error(code="malformed_json", detail=_short(str(exc)), where="$")
    except RecursionError:
        error = Error(code="malformed_json", detail="nested too deeply to decode", where="$")
    except MemoryError:
        error = Error(code="malformed_json", detail=f"too large to decode ({len(data)} bytes)", where="$")
    except Exception as exc:  # anything else msgspec might raise: still an answer, never an escape
        error = Error(code="malformed_json", detail=_short(f"{type(exc).__name__}: {exc}"), where="$")
    earlier = _LEGACY.get(kind)
    if earlier is not None and error.code == "invalid_field":
        try:
            return earlier(data)
        except DecodeError:
            pass
    raise DecodeError(error) from None
