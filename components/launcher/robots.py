"""A deployment file's ``[robots]`` template: the same peers for each robot of a fleet.

::

    [robots]
    names = ["r1", "r2", "r3"]            # or: count = 10 (and prefix = "q": q1 .. q10)
    starts = ["Home", "Lab", "MailRoom"]  # each robot's start, in order (cycled if shorter)
    hosts = ["a", "b", "c"]               # optional: each robot's host, in order (cycled if shorter)

    [[robots.peers]]                      # each robot runs these, as [[peers]] entries
    name = "scheduler"
    kind = "scheduler"
    [[robots.peers]]
    name = "subtask"
    kind = "subtask"
    config = { map = "office" }           # its start comes from starts

The template is expanded when the file is loaded, into the peers a file
would list by hand: for each robot, each template peer with ``robot`` set to
the robot's name, its ``host`` (from ``hosts``, unless the peer names its
own) and, for a ``subtask`` peer, ``config.start`` from ``starts``.  A
``fleet`` peer of the file that lists no ``robots`` gets the template's.
The robots' peers start after the file's own ``[[peers]]``, except a fleet
layer, which starts last.  Everything is then checked as listed peers are,
and a fault names the template's place (``robots.starts[3]``,
``robot q4: robots.peers[1].config``).
"""

from __future__ import annotations

from typing import Any

import msgspec

from opportune.schemas.common import Error

from .spec import DeploymentError, DeploymentFile, PeerSpec

Placed = list[tuple["PeerSpec", str]]  # each peer, and where the file says it


def expand(spec: DeploymentFile, where: str) -> tuple[Placed, list[Error]]:
    """The file's peers and the template's, each with its place in the file; the template's faults."""
    own: Placed = [(p, f"{where}, peers[{k}]") for k, p in enumerate(spec.peers)]
    template = spec.robots
    if template is None:
        return own, []
    names, errors = _names(spec, where)
    errors += _starts(template.starts, template.peers, where)
    for j, p in enumerate(template.peers):
        if p.robot is not None:
            errors.append(Error(code="invalid_field", where=f"{where}, robots.peers[{j}].robot",
                                detail="a template peer runs for each robot: its robot is each robot's name"))  # fmt: skip
    if not template.peers:
        errors.append(Error(code="no_peers", detail="the template lists no peer for its robots ([[robots.peers]])",
                            where=f"{where}, robots.peers"))  # fmt: skip
    if errors:
        return own, errors
    robots: Placed = []
    for k, name in enumerate(names):
        for j, p in enumerate(template.peers):
            config = dict(p.config)
            if p.kind == "subtask" and template.starts:
                config["start"] = template.starts[k % len(template.starts)]
            host = p.host or (template.hosts[k % len(template.hosts)] if template.hosts else None)
            peer = msgspec.structs.replace(p, robot=name, host=host, config=config)
            robots.append((peer, f"{where}, robot {name}: robots.peers[{j}]"))
    fleets = [(_with_robots(p, names), place) for p, place in own if p.kind == "fleet"]
    return [x for x in own if x[0].kind != "fleet"] + robots + fleets, []


def _names(spec: DeploymentFile, where: str) -> tuple[list[str], list[Error]]:
    template = spec.robots
    assert template is not None
    place = f"{where}, robots"
    if template.names and template.count:
        return [], [Error(code="invalid_field", where=place,
                          detail="give the robots' names or their count, not both")]  # fmt: skip
    if not template.names and not template.count:
        return [], [Error(code="no_peers", where=place,
                          detail="the template names no robot: names = [...] or count = N")]  # fmt: skip
    names = list(template.names) or [f"{template.prefix}{k}" for k in range(1, template.count + 1)]
    errors: list[Error] = []
    seen: set[str] = set()
    for k, name in enumerate(names):
        at = f"{place}.names[{k}]" if template.names else f"{place}.prefix"
        if name in seen:
            errors.append(Error(code="duplicate_peer", detail=f"robot {name!r} named twice", where=at))
        if name == spec.robot:
            errors.append(Error(code="invalid_field", where=at,
                                detail=f"robot {name!r} is the file's own namespace (robot = {spec.robot!r})"))  # fmt: skip
        seen.add(name)
    return names, errors


def _starts(starts: list[str], peers: list[PeerSpec], where: str) -> list[Error]:
    """Each start is a place on the map of every subtask peer of the template."""
    from opportune.components.domain.building import find_map
    from opportune.components.errors import InputError

    errors: list[Error] = []
    for j, p in enumerate(peers):
        if p.kind != "subtask" or not starts:
            continue
        reference = str(p.config.get("map", "office"))
        try:
            known = {loc.name for loc in find_map(reference).locations}
        except (InputError, OSError):
            continue  # the peer's own check says what is wrong with its map
        for k, start in enumerate(starts):
            if start not in known:
                errors.append(Error(code="unknown_location", where=f"{where}, robots.starts[{k}]",
                                    detail=f"{start!r} is not a place on map {reference!r} (of robots.peers[{j}])"))  # fmt: skip
    return errors


def _with_robots(peer: PeerSpec, names: list[str]) -> PeerSpec:
    if "robots" in peer.config:
        return peer
    return msgspec.structs.replace(peer, config={**peer.config, "robots": list(names)})


def with_count(data: dict[str, Any], count: int, where: str) -> dict[str, Any]:
    """The file's data with its template's robots replaced by ``count`` of them;
    a fleet peer's own list of robots follows."""
    template = data.get("robots")
    if not isinstance(template, dict):
        raise DeploymentError(Error(code="invalid_field", where=f"{where}, robots",
                                    detail="--robots needs a file with a [robots] template"))  # fmt: skip
    template = {k: v for k, v in template.items() if k != "names"}
    peers = [
        {**p, "config": {k: v for k, v in p.get("config", {}).items() if k != "robots"}}
        if isinstance(p, dict) and p.get("kind") == "fleet" else p
        for p in data.get("peers", [])
    ]  # fmt: skip
    return {**data, "robots": {**template, "count": count}, "peers": peers}
