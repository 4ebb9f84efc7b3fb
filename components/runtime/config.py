"""The configuration every peer shares, as a strict msgspec Struct.

A peer is started as ``python -m <module> --config JSON`` (the launcher does
this); each peer's own config type extends :class:`PeerConfig`, and an
unknown or mistyped field stops the peer at once with the field's path.
"""

from __future__ import annotations

import argparse
from typing import Annotated, Any, Literal, TypeVar

import msgspec

from opportune.components.errors import InputError
from opportune.schemas.codec import validation_place
from opportune.schemas.common import Error
from opportune.schemas.keys import chunk
from opportune.schemas.names import NAME_MAX

C = TypeVar("C", bound="PeerConfig")
# The robot and the peer's name are chunks of its keys (opportune/<robot>/alive/<name>): no ':', which
# a schemas.common.Name allows, nor '/ * $ ? #'; checked in __post_init__ by the rule of every key.
_KeyChunk = Annotated[str, msgspec.Meta(min_length=1, max_length=NAME_MAX)]


class PeerConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    robot: _KeyChunk  # the namespace: opportune/<robot>/...
    name: _KeyChunk  # the peer's name: its liveliness token is alive/<name>
    zenoh: str = "peer"  # a JSON5 file: a built-in name in deploy/zenoh/ or a path
    listen: list[str] = []  # overrides listen/endpoints
    connect: list[str] = []  # overrides connect/endpoints
    zenoh_overrides: dict[str, Any] = {}  # any other config key -> JSON value
    # A security profile's credentials folder (``opportune certs``); the peer's
    # ``name`` is its identity in it (runtime/session.py, docs/security.md).
    credentials: str = ""
    # A JSON file with the deployment's access-control block (the launcher writes it
    # from every peer's resolved keys, components/security/acl.py); "" keeps the profile's.
    access_control: str = ""
    speed: Annotated[float, msgspec.Meta(gt=0, le=100_000)] = 1.0
    # The mission epoch (wall time).  None: the peer reads it from stdin once it
    # is ready, so the launcher can start the clock when every peer is up.
    epoch: float | None = None
    # The building's time of day (runtime/timeofday.py): its zone ("" the
    # machine's) and what mission time 0 stands for ("" the epoch).
    timezone: str = ""
    mission_start: str = ""
    # Stop when the process that started us goes away (no orphan peers).
    watch_parent: bool = False
    log_level: Literal["DEBUG", "INFO", "WARNING", "ERROR"] = "INFO"
    # The lowest level of the lines also published on data/log (runtime/wirelog.py), and how
    # many a second at most (a burst of four times that at once); "off": none.
    wire_log: Literal["DEBUG", "INFO", "WARNING", "ERROR", "off"] = "INFO"
    wire_log_rate: Annotated[float, msgspec.Meta(gt=0, le=1000)] = 5.0

    def __post_init__(self) -> None:
        # the rule of every key (schemas/keys.py, as a deployment file's names and a fleet's robots): a
        # ValueError, said by msgspec as the config's, naming the field, the value and the character;
        # a subclass's own __post_init__ calls this one first
        chunk(self.robot, "robot: robot")
        chunk(self.name, "name: peer name")


def parse_config(argv: list[str] | None, kind: type[C], prog: str) -> C:
    parser = argparse.ArgumentParser(prog=prog, description=f"run the {prog} peer")
    parser.add_argument("--config", required=True, help="the peer's configuration as JSON")
    args = parser.parse_args(argv)
    return decode_config(args.config, kind)


def over_defaults(data: Any, kind: Any) -> Any:
    """``data`` with each table given for a field whose default is a Struct laid over
    that default, nested ones too: ``options = { time_limit_s = 5 }`` changes the
    time limit and keeps the peer's other options (not the type's defaults).  What
    is not a table is left as it is, for the type check to judge."""
    if not isinstance(data, dict) or not (isinstance(kind, type) and issubclass(kind, msgspec.Struct)):
        return data
    out = dict(data)
    for field in msgspec.structs.fields(kind):
        given = out.get(field.encode_name)
        default = field.default
        if isinstance(given, dict) and isinstance(default, msgspec.Struct):
            base = msgspec.to_builtins(default)
            out[field.encode_name] = over_defaults({**base, **given}, type(default))
    return out


def decode_config(text: str | bytes, kind: type[C]) -> C:
    try:
        data = msgspec.json.decode(text)
    except (msgspec.DecodeError, RecursionError) as exc:
        raise InputError(Error(code="malformed_config", detail=str(exc)[:500], where=kind.__name__)) from None
    try:
        return msgspec.convert(over_defaults(data, kind), kind, strict=True)
    except msgspec.ValidationError as exc:
        detail, path = validation_place(exc)
        raise InputError(Error(code="invalid_field", detail=detail, where=f"{kind.__name__} {path}")) from None


def convert_config(data: dict[str, Any], kind: type[C], where: str) -> C:
    """Build a config from decoded TOML, for the launcher to check before starting."""
    try:
        return msgspec.convert(over_defaults(data, kind), kind, strict=True)
    except msgspec.ValidationError as exc:
        detail, path = validation_place(exc)
        place = f"{where}, {path.removeprefix('$.')}" if path != "$" else where
        raise InputError(Error(code="invalid_field", detail=detail, where=place)) from None
