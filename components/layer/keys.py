"""The key expressions a layer serves, by role, as a deployment file names them.

A layer declares the roles it serves and a default for each, built by
``schemas/keys.py`` (the one module that knows the key space).  A deployment
file may point any role elsewhere with ``keys = { role = "..." }``; such a
key is relative to the robot's namespace ``opportune/<robot>/`` unless it
starts with ``opportune/``, and ``{robot}`` in it stands for the robot's name.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import zenoh

from opportune.schemas.keys import ROOT, Keys

# A role's default: the key expression for a robot's namespace.
Default = Callable[[Keys], str]


def resolve(robot: str, key: str) -> str:
    """A deployment file's key for ``robot``: ``data/nav/pose`` -> ``opportune/<robot>/data/nav/pose``."""
    key = key.replace("{robot}", robot).strip("/")
    return key if key == ROOT or key.startswith(f"{ROOT}/") else f"{ROOT}/{robot}/{key}"


def key_problems(given: Mapping[str, str], roles: Mapping[str, Default]) -> list[str]:
    """What is wrong with a deployment file's ``keys``: unknown roles, bad expressions."""
    problems = []
    for role, key in given.items():
        if role not in roles:
            problems.append(
                f"keys.{role}: unknown role; this layer serves {', '.join(sorted(roles)) or 'none'}"
            )
            continue
        try:
            zenoh.KeyExpr(resolve("robot", key))
        except zenoh.ZError as exc:
            reason = str(exc).split(" at /", 1)[0]  # Zenoh appends its source file
            problems.append(f"keys.{role}: {key!r} is not a key expression ({reason})")
    return problems


def layer_keys(robot: str, given: Mapping[str, str], roles: Mapping[str, Default]) -> dict[str, str]:
    """Every role's key expression for ``robot``: the file's where it names one, else the default."""
    keys = Keys(robot)
    return {
        role: resolve(robot, given[role]) if role in given else default(keys)
        for role, default in roles.items()
    }


def fill(key: str, chunks: tuple[str, ...]) -> str:
    """Put ``chunks`` in the ``*`` of ``key`` in order (``data/status/*`` + ``t1`` -> ``data/status/t1``)."""
    parts = key.split("/")
    stars = [k for k, p in enumerate(parts) if p == "*"]
    if len(stars) != len(chunks):
        raise ValueError(f"{key} has {len(stars)} '*' to fill, got {len(chunks)} chunks")
    for k, chunk in zip(stars, chunks, strict=True):
        if not chunk or any(c in chunk for c in "/*$?#"):
            raise ValueError(f"{chunk!r} is not a key chunk")
        parts[k] = chunk
    return "/".join(parts)
