"""Reading TOML data files into typed Structs, with errors that say where.

Built-in data (the office map, the catalog) ships inside the package as
``opportune.deploy``; a name such as ``office`` resolves there, a path (it
ends in ``.toml`` or holds a ``/``) is kept as given, relative to the file
that names it when it is relative.

A data file is read with care, because whoever wrote it may not mean well:
only a regular file (a link to ``/dev/zero`` or a pipe is refused before a
byte is read), at most :data:`MAX_FILE_BYTES`, and one whose arrays or
tables nest too deep for the parser is refused with its line and column.
Errors never quote the file's content.
"""

from __future__ import annotations

import os
import re
import stat
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

import msgspec

from opportune.components.errors import InputError
from opportune.schemas.codec import validation_place
from opportune.schemas.common import Error

T = TypeVar("T")

# The largest data file read: a pool of a thousand tasks is a few hundred kB.
MAX_FILE_BYTES = 16 * 1024 * 1024
# Arrays and inline tables nested deeper than this are refused (the TOML
# parser recurses per level; the data files here nest two or three deep).
MAX_NESTING = 64


def read_text(path: Path, error: type[InputError] = InputError, limit: int = MAX_FILE_BYTES) -> str:
    """The text of a regular file of at most ``limit`` bytes, or ``error`` naming it."""
    where = str(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)  # a pipe must not block the open
    except FileNotFoundError:
        raise error(Error(code="file_not_found", detail="no such file", where=where)) from None
    except OSError as exc:
        raise error(Error(code="unreadable_file", detail=exc.strerror or str(exc), where=where)) from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        kind = "a folder" if stat.S_ISDIR(mode) else "a device, a pipe or a socket"
        detail = f"not a regular file ({kind}): nothing was read"
        raise error(Error(code="not_a_file", detail=detail, where=where))
    with os.fdopen(fd, "rb") as f:
        try:
            data = f.read(limit + 1)
        except OSError as exc:
            raise error(Error(code="unreadable_file", detail=exc.strerror or str(exc), where=where)) from None
    if len(data) > limit:
        detail = f"larger than {limit // (1024 * 1024)} MiB: read no further"
        raise error(Error(code="file_too_large", detail=detail, where=where))
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        detail = f"not UTF-8 text (byte {exc.start}, line {line})"
        raise error(Error(code="unreadable_file", detail=detail, where=where)) from None


_AT = re.compile(r"\s*\(at line (\d+), column (\d+)\)")
_AT_END = re.compile(r"\s*\(at end of document\)")


def read_toml(path: Path, error: type[InputError] = InputError) -> dict[str, Any]:
    text = read_text(path, error)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        detail, place = str(exc), str(path)
        if m := _AT.search(detail):
            detail, place = _AT.sub("", detail), f"{path}, line {m.group(1)}, column {m.group(2)}"
        elif _AT_END.search(detail):
            detail, place = _AT_END.sub("", detail) + " (at the end of the file)", f"{path}, line {text.count(chr(10)) + 1}"
        raise error(Error(code="malformed_toml", detail=detail, where=place)) from None
    except RecursionError:
        line, column = too_deep(text) or (0, 0)
        place = f"{path}, line {line}, column {column}" if line else str(path)
        detail = f"arrays or inline tables nested more than {MAX_NESTING} levels deep"
        raise error(Error(code="malformed_toml", detail=detail, where=place)) from None


def too_deep(text: str, limit: int = MAX_NESTING) -> tuple[int, int] | None:
    """Where (line, column, from 1) arrays or inline tables first nest deeper than
    ``limit``, outside strings and comments; None if they never do."""
    depth, line, start, k, n = 0, 1, 0, 0, len(text)
    while k < n:
        ch = text[k]
        if ch == "\n":
            line, start = line + 1, k + 1
        elif ch == "#":
            k = text.find("\n", k)
            if k < 0:
                return None
            continue
        elif ch in "\"'":
            quote = ch * 3 if text.startswith(ch * 3, k) else ch
            k += len(quote)
            while k < n and not text.startswith(quote, k):
                if text[k] == "\\" and ch == '"':
                    k += 1
                elif text[k] == "\n":
                    if len(quote) == 1:
                        break  # an unclosed one-line string: the parser says so
                    line, start = line + 1, k + 1
                k += 1
            k += len(quote)
            continue
        elif ch in "[{":
            depth += 1
            if depth > limit:
                return line, k - start + 1
        elif ch in "]}":
            depth = max(0, depth - 1)
        k += 1
    return None


def convert(data: object, kind: type[T], where: str, error: type[InputError] = InputError) -> T:
    """Convert decoded TOML to a Struct; a mismatch names its path in the file."""
    try:
        return msgspec.convert(data, kind, strict=True)
    except msgspec.ValidationError as exc:
        detail, path = validation_place(exc)
        field = path.removeprefix("$").removeprefix(".")
        if missing := _MISSING.search(detail):  # msgspec names the object it is missing from: name the field
            field = f"{field}.{missing.group(1)}" if field else missing.group(1)
        place = f"{where}, {field}" if field else where
        raise error(Error(code="invalid_field", detail=detail, where=place)) from None


_MISSING = re.compile(r"missing required field `([^`]{1,80})")


def builtin(relative: str) -> Path:
    """Path of a data file shipped in ``opportune.deploy`` (``maps/office.toml``)."""
    return Path(str(resources.files("opportune.deploy").joinpath(relative)))


def is_path(reference: str) -> bool:
    """A reference names a file (rather than a built-in): it ends in ``.toml`` or holds a ``/``."""
    return reference.endswith(".toml") or "/" in reference or reference.startswith(".")


WHAT = {"": "deployment", "maps": "map", "pools": "pool", "scenarios": "scenario"}


def builtin_names(folder: str) -> list[str]:
    """The built-in names of a folder of ``opportune.deploy`` ("" the deployments)."""
    base = resources.files("opportune.deploy")
    if folder:
        base = base.joinpath(folder)
    names = sorted(p.name.removesuffix(".toml") for p in base.iterdir() if p.name.endswith(".toml"))
    return [n for n in names if n != "catalog"] if not folder else names


def builtin_named(folder: str, name: str) -> Path:
    """The built-in file ``name`` of ``folder``; an unknown name lists the valid ones."""
    path = builtin(f"{folder}/{name}.toml" if folder else f"{name}.toml")
    try:
        found = path.is_file()
    except OSError:  # a name too long for a file name (ENAMETOOLONG): no built-in has it
        found = False
    if not found:
        what = WHAT.get(folder, folder)
        raise InputError(
            Error(
                code="unknown_builtin",
                detail=f"no built-in {what} {name[:80]!r}: the built-in {what}s are "
                f"{', '.join(builtin_names(folder))} (or give the path of a .toml file)",
                where=name[:80],
            )
        )
    return path


def resolve(reference: str, folder: str, relative_to: Path | None) -> Path:
    """A data file named by a pool or deployment file: a path, kept as given
    (a relative one is relative to the naming file), or a built-in name."""
    if is_path(reference):
        path = Path(reference)
        if not path.is_absolute() and relative_to is not None:
            path = relative_to.parent / path
        return path
    return builtin_named(folder, reference)
