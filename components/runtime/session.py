"""Opening a Zenoh session from a JSON5 file in ``deploy/zenoh/`` with overrides.

The pitfalls in docs/zenoh.md shape this: sessions are always closed (a ``with`` block),
multicast scouting is off in the shipped files (peers meet on loopback through
the endpoints the launcher gives them, and gossip), and nothing forks after
``zenoh.open``.

A security profile (``deploy/zenoh/secure.json5``, ``password.json5``) names
each process's own credentials with placeholders, because every peer loads
the same file but presents its own certificate or password: ``{credentials}``
is the folder ``opportune certs`` wrote, ``{name}`` the process's identity (a
peer's name, ``launcher``, ``client``), ``{password}`` that identity's password
in ``{credentials}/users.txt`` (docs/security.md).
"""

from __future__ import annotations

import json
import re
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import zenoh

from opportune.components.domain.files import builtin
from opportune.components.errors import InputError, Unreachable
from opportune.schemas.common import Error

PLACEHOLDER = re.compile(r"\{(credentials|name|password)\}")
# Where in Zenoh's Rust source an error was made ("... at /root/.cargo/.../tcp.rs:61."), and
# the operating system's reason inside one ("Address already in use (os error 98)").
_RUST_PLACE = re.compile(r"\s+at \S+\.rs:\d+\.?")
_OS_ERROR = re.compile(r"[^:\[\]]+ \(os error \d+\)")

# Zenoh 1.x puts every message over 3 KiB between peers of one machine into a
# shared-memory pool of 16 MiB that the sender creates on its first such message
# (/dev/shm/<id>.zenoh), and every receiver maps it.  A receiver keeps a pool
# mapped after its sender died, so each restart of a peer that sends large
# messages (a task layer's pool, a scheduler's plan) added up to 16 MiB to the
# resident memory of every peer that heard it, for good: the steps of the
# seven-day soak (bench/results/soak-7d-3r-before.md).  Our messages are small
# enough for loopback TCP, so shared memory is off unless a profile names it.
SHARED_MEMORY_OFF: dict[str, Any] = {"transport/shared_memory/enabled": False}


def config_path(reference: str) -> Path:
    """``peer`` names ``deploy/zenoh/peer.json5`` of the installed package; a path is a path."""
    if reference.endswith(".json5") or "/" in reference:
        return Path(reference)
    return builtin(f"zenoh/{reference}.json5")


def zenoh_config(
    reference: str = "peer",
    *,
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    overrides: Mapping[str, Any] | None = None,
    credentials: str = "",
    identity: str = "",
    access_control: str = "",
) -> zenoh.Config:
    path = config_path(reference)
    text = _text(reference)
    if PLACEHOLDER.search(text):
        from opportune.components.security.profile import fill_credentials

        text = fill_credentials(text, str(path), credentials, identity)
    conf = _parse(text, path)
    settings: dict[str, Any] = dict(SHARED_MEMORY_OFF) if "shared_memory" not in text else {}
    settings.update(overrides or {})
    if access_control:  # the deployment's own rules (acl.py), in place of the profile's
        try:
            settings["access_control"] = json.loads(Path(access_control).read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InputError(Error(code="invalid_zenoh_config", detail=str(exc), where=access_control)) from None
    if listen:
        settings["listen/endpoints"] = list(listen)
    if connect:
        settings["connect/endpoints"] = list(connect)
    for key, value in settings.items():
        try:
            conf.insert_json5(key, json.dumps(value))
        except Exception as exc:
            raise InputError(
                Error(code="invalid_zenoh_config", detail=f"{key} = {value!r}: {exc}", where=str(path))
            ) from None
    return conf


def open_session(
    reference: str = "peer",
    *,
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    overrides: Mapping[str, Any] | None = None,
    credentials: str = "",
    identity: str = "",
    access_control: str = "",
) -> zenoh.Session:
    """Open a session; use it in a ``with`` block so it is always closed."""
    conf = zenoh_config(
        reference,
        listen=listen,
        connect=connect,
        overrides=overrides,
        credentials=credentials,
        identity=identity,
        access_control=access_control,
    )
    try:
        return zenoh.open(conf)
    except zenoh.ZError as exc:
        if json.loads(conf.get_json("mode") or '"peer"') != "client" or "Unable to connect" not in str(exc):
            raise
        # A client opens only once it is connected (a peer comes up alone and goes on trying):
        # within the profile's connect/timeout_ms nothing accepted the link.
        waited = json.loads(conf.get_json("connect/timeout_ms") or "0")
        within = f" within {int(waited) / 1000:g} s" if isinstance(waited, int) and waited > 0 else ""
        raise Unreachable(
            Error(
                code="unavailable",
                detail=f"could not connect to {', '.join(connect) or 'the profile endpoints'}{within}: "
                "is the deployment running there?",
                where=str(config_path(reference)),
            )
        ) from None


def scheme(reference: str = "peer") -> str:
    """The locator scheme a profile listens on (``tcp``, ``tls``), from its listen/endpoints.

    The launcher gives every peer endpoints of that scheme on loopback, so a
    profile that turns TLS on needs no other change to the launcher."""
    # the placeholders filled with anything: only the endpoints are read here
    conf = _parse(PLACEHOLDER.sub("x", _text(reference)), config_path(reference))
    endpoints = json.loads(conf.get_json("listen/endpoints") or "[]")
    if isinstance(endpoints, dict):  # the per-mode form {peer: [...], router: [...]}
        endpoints = endpoints.get("peer", [])
    return str(endpoints[0]).split("/", 1)[0] if endpoints else "tcp"


def denies_by_default(reference: str = "peer") -> bool:
    """The profile's access control denies what it does not allow (``secure``): a
    deployment then gets rules of its own, from its peers' keys (acl.py)."""
    conf = _parse(PLACEHOLDER.sub("x", _text(reference)), config_path(reference))
    enabled = json.loads(conf.get_json("access_control/enabled") or "false")
    return bool(enabled) and json.loads(conf.get_json("access_control/default_permission") or '""') == "deny"


def known_by_certificate(reference: str) -> bool:
    """A client profile whose peers know it by its certificate's name (mutual TLS, ``secure-client``):
    the secure profile's rules then hold that name to what the topic table lets its role do, and
    deny the rest. (Under ``password-client`` every name but ``client`` may do anything.)"""
    conf = _parse(PLACEHOLDER.sub("x", _text(reference)), config_path(reference))
    return bool(json.loads(conf.get_json("transport/link/tls/enable_mtls") or "false"))


def zenoh_reason(exc: BaseException) -> str:
    """What a Zenoh error says, for people: without the places in Zenoh's Rust source it carries,
    and only the operating system's reason when it gives one (a port taken, an address not this
    machine's: "Address already in use (os error 98)")."""
    text = _RUST_PLACE.sub("", str(exc)).strip()
    said = _OS_ERROR.search(text)
    return said.group(0).strip() if said else text


def uses_credentials(reference: str = "peer") -> bool:
    """The profile reads a credentials folder (``{credentials}`` in it: ``secure``, ``password``)."""
    return "{credentials}" in _text(reference)


def warn_unused_credentials(credentials: str, reference: str, of: str) -> None:
    """``--credentials`` given under a profile that reads none, said on stderr (and nothing else
    done): whoever gave them may think the deployment, or the client's link to it, secured.
    ``opportune up`` and the clients alike; ``of`` says whose profile it is."""
    if credentials and not uses_credentials(reference):
        print(f"warning: --credentials {credentials} is not used: Zenoh profile {reference!r} {of} reads no "
              "credentials (a secure deployment names a security profile: docs/security.md)",
              file=sys.stderr, flush=True)  # fmt: skip


def check_profile(reference: str) -> Error | None:
    """What is wrong with a profile (a deployment file names it), None if it parses.

    Its placeholders are filled with anything: the credentials are checked when
    a peer fills them with its own (security/profile.py)."""
    try:
        _parse(PLACEHOLDER.sub("x", _text(reference)), config_path(reference))
    except InputError as exc:
        return exc.errors[0]
    return None


# Zenoh's JSON5 parser quotes the line it stopped at (" --> 1:1 | root:x:0:0..."):
# the position and what it expected are kept, never the file's text.
_AT = re.compile(r"-->\s*(\d+):(\d+)")
_EXPECTED = re.compile(r"^\s*=\s*(.+)$", re.MULTILINE)
MAX_PROFILE_BYTES = 1024 * 1024


def _parse(text: str, path: Path) -> zenoh.Config:
    try:
        return zenoh.Config.from_json5(text)
    except Exception as exc:  # zenoh raises ZError with the parser's message
        message = str(exc)
        at, expected = _AT.search(message), _EXPECTED.search(message)
        if at is not None:
            what = expected.group(1) if expected else "a syntax error"
            detail = f"not a Zenoh JSON5 config: at line {at.group(1)}, column {at.group(2)}: {what}"
        else:  # a value of the wrong kind: serde names the field and the value, not the file
            detail = message.split(" at /", 1)[0][:300]
        raise InputError(Error(code="invalid_zenoh_config", detail=detail, where=str(path))) from None


def _text(reference: str) -> str:
    from opportune.components.domain.files import read_text

    return read_text(config_path(reference), limit=MAX_PROFILE_BYTES)


def loopback(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


def wait_alive(session: zenoh.Session, key: str, timeout_s: float) -> bool:
    """Wait until a liveliness token matching ``key`` is visible from ``session``.

    A peer that has just joined reaches the others once gossip has connected
    it to them; until then their services are not routable and a query gets
    no reply at all.  The token is declared after the services, so seeing it
    means they can be asked."""
    deadline = time.monotonic() + timeout_s
    while True:
        if any(r.ok is not None for r in session.liveliness().get(key, timeout=min(0.5, timeout_s))):
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.05)
