"""The version the wire says: each message carries the Opportune release that sent it.

Every put, query and reply of Opportune's (components/runtime/wire.py) carries a Zenoh
attachment, ``opportune <version>``: what a peer of an older or newer release sent, it can
tell, and when such a message does not decode, the error names both versions instead of a
field alone.  A peer of 0.2.0 or earlier attaches nothing; their messages read as before.

The rule between versions (docs/architecture.md, "Durability and failures"): a new field has
a default and is left out while at its default, so what an older peer sends decodes here,
and what this version sends an older one decodes there unless it uses the new field; then
the older peer refuses it (an unknown field) and this side says which versions met.
"""

from __future__ import annotations

from typing import Any

VERSION = "0.3.0"  # the release this wire is: raised with pyproject.toml's version (a test keeps them equal)
_PREFIX = "opportune "
EARLIER = "0.2.0 or earlier"  # a message with no version attached


def attachment() -> bytes:
    return f"{_PREFIX}{VERSION}".encode()


ATTACHMENT = attachment()


def version_of(attached: Any) -> str:
    """The release a message's attachment names (a ZBytes, bytes or None); ``EARLIER`` when none."""
    if attached is None:
        return EARLIER
    raw = attached.to_bytes() if hasattr(attached, "to_bytes") else bytes(attached)
    text = raw[:80].decode("utf-8", "replace")
    return text.removeprefix(_PREFIX) if text.startswith(_PREFIX) else f"unknown ({text!r})"


def between(theirs: str, who: str) -> str:
    """A sentence naming both versions, for an error between peers of different releases ('' if the same)."""
    if theirs == VERSION:
        return ""
    return f" ({who} is Opportune {theirs}, this peer {VERSION}: upgrade both to the same release)"
