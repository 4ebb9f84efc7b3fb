"""Who may do what on the key space: the access-control rules of the secure profiles.

Zenoh's access control (``access_control`` in a profile) filters each message
on each link, on the way out (``egress``, the subject is the receiver) and on
the way in (``ingress``, the subject is the sender); every process of a
deployment loads the same rules, so a message between two processes is
checked at both ends.  The rules here are written per role, as what the role
*sends*:

- ``publishes K``:  its puts on K come in; it may hear of anyone's subscribers
- ``subscribes K``: its subscriber declarations on K come in; puts on K go out to it
- ``serves K``:     its queryable declarations and replies on K come in; queries on K go out to it
- ``asks K``:       its queries on K come in; queryables and replies on K go out to it

and everything else is denied (``default_permission: "deny"``).  So only the
user layer takes requests from outside (a client may ask ``srv/user`` only),
only the task layer commands the robot (``data/command``), only the scheduler
answers solves (``srv/solve``); a client reads task statuses, never the
robot's state.  A subject is a certificate's common name (``secure``) or a
user name: a peer's name is its identity.  The ``password`` profile cannot
use these (see :func:`client_denials`).

The profiles in ``deploy/zenoh/`` hold the block this module renders
(``python -m opportune.components.security.acl``); a unit test keeps them equal.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from typing import Any, Literal

PREFIX = "opportune/*/"  # every robot's namespace: one profile serves a fleet
ALIVE = f"{PREFIX}alive/*"
ANY = f"{PREFIX}**"


@dataclass(frozen=True)
class Role:
    publishes: tuple[str, ...] = ()
    subscribes: tuple[str, ...] = ()
    serves: tuple[str, ...] = ()
    asks: tuple[str, ...] = ()
    token: bool = True  # declares a liveliness token (a peer); clients only watch them


ROLES: dict[str, Role] = {
    "scheduler": Role(serves=("srv/solve",)),
    "task": Role(
        serves=("srv/tasks",),
        asks=("srv/solve",),
        subscribes=("data/state",),
        publishes=(
            "data/command",
            "data/pool",
            "data/schedule",
            "data/solve/**",
            "data/events",
            "data/decisions",
        ),
    ),
    "subtask": Role(
        subscribes=("data/command", "data/world", "data/nav/pose"), publishes=("data/state", "data/nav/goal")
    ),
    # the navigation layer under the subtask layer (docs/layers.md)
    "navigation": Role(subscribes=("data/nav/goal",), publishes=("data/nav/pose",)),
    "user": Role(
        serves=("srv/user",),
        asks=("srv/tasks",),
        subscribes=("data/pool",),
        publishes=("data/status/*", "data/user/**"),
    ),
    "world": Role(publishes=("data/world",), asks=("srv/user",)),
    # a fleet layer (docs/fleet.md): the user layer of its own namespace, a client of its robots'
    "fleet": Role(
        serves=("srv/user", "srv/tasks"),
        asks=("srv/user", "srv/tasks", "srv/solve"),
        subscribes=("data/status/*",),
        publishes=("data/status/*", "data/assignments"),
    ),
    "recorder": Role(subscribes=("**",)),
    # the operator's own process: it watches the deployment (demo, status) and may ask for a snapshot
    "launcher": Role(subscribes=("data/**",), asks=("srv/user", "srv/tasks"), token=False),
    # opportune observe: reads the pool, the schedule, the robot, its pose and the decisions; sends nothing
    "observer": Role(
        subscribes=("data/pool", "data/schedule", "data/state", "data/nav/pose", "data/decisions"),
        token=False,
    ),
    # people and programs from outside: submit and cancel through the user layer, follow statuses
    "client": Role(subscribes=("data/status/*",), asks=("srv/user",), token=False),
}

Flow = Literal["ingress", "egress"]


def _rule(rule_id: str, flow: Flow, messages: list[str], keys: tuple[str, ...]) -> dict[str, Any]:
    return {
        "id": rule_id,
        "permission": "allow",
        "flows": [flow],
        "messages": messages,
        "key_exprs": [ANY if k == ANY else PREFIX + k for k in keys],
    }


def role_rules(name: str, role: Role) -> list[dict[str, Any]]:
    rules = []
    if role.publishes:
        rules.append(_rule(f"{name} publishes", "ingress", ["put", "delete"], role.publishes))
        # a publisher must hear of subscribers, however wide (the recorder's is opportune/<robot>/**):
        # learning that someone listens gives nothing away, each put is still checked on its key
        rules.append(_rule(f"{name} hears subscribers", "egress", ["declare_subscriber"], (ANY,)))
    if role.subscribes:
        rules.append(_rule(f"{name} subscribes", "ingress", ["declare_subscriber"], role.subscribes))
        rules.append(_rule(f"{name} receives", "egress", ["put", "delete"], role.subscribes))
    if role.serves:
        rules.append(_rule(f"{name} serves", "ingress", ["declare_queryable", "reply"], role.serves))
        rules.append(_rule(f"{name} is asked", "egress", ["query"], role.serves))
    if role.asks:
        rules.append(_rule(f"{name} asks", "ingress", ["query"], role.asks))
        rules.append(_rule(f"{name} is answered", "egress", ["declare_queryable", "reply"], role.asks))
    watch = ["liveliness_query", "declare_liveliness_subscriber"]
    rules.append(_rule(f"{name} watches liveliness", "ingress", watch, ("alive/*",)))
    rules.append(_rule(f"{name} sees liveliness", "egress", ["liveliness_token", *watch], ("alive/*",)))
    if role.token:
        rules.append(_rule(f"{name} is alive", "ingress", ["liveliness_token"], ("alive/*",)))
    return rules


def access_control(by: Literal["cert_common_names", "usernames"]) -> dict[str, Any]:
    """The ``access_control`` block, subjects matched by certificate common name or user name."""
    rules: list[dict[str, Any]] = []
    policies = []
    for name, role in ROLES.items():
        own = role_rules(name, role)
        rules += own
        policies.append({"id": name, "rules": [r["id"] for r in own], "subjects": [name]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": [{"id": name, by: [name]} for name in ROLES],
        "policies": policies,
    }


# -- the password profile ----------------------------------------------------
# Zenoh's usrpwd tells only the *accepting* end of a link who opened it (checked on
# 1.10.2: an ACL by user name on the opener's side never matches), so in a mesh
# of peers, where either end may open, an allow-list by user name would cut the
# peers off from each other.  The password profile therefore admits by password
# (no password in the dictionary: no session at all), trusts every admitted
# peer (default allow), and denies the ``client`` user what it must not do:
# clients never listen, so every client link is opened by the client and
# accepted by a peer, which knows its user name.
CLIENT_MAY_NOT_READ = ("data/*", "data/solve/**", "data/user/**")  # everything but data/status/*


def client_denials(user: str = "client") -> dict[str, Any]:
    deny = [
        # nothing published, served or declared alive by a client
        ("publish", "ingress", ["put", "delete", "declare_queryable", "reply", "liveliness_token"], ("**",)),
        # it asks only the user layer
        ("ask", "ingress", ["query"], ("srv/tasks", "srv/solve")),
        ("be answered", "egress", ["reply"], ("srv/tasks", "srv/solve")),
        # it reads statuses only
        ("read", "egress", ["put", "delete"], CLIENT_MAY_NOT_READ),
    ]
    rules = []
    for what, flow, messages, keys in deny:
        rule = _rule(f"{user} may not {what}", flow, messages, keys)  # type: ignore[arg-type]
        rule["permission"] = "deny"
        rules.append(rule)
    return {
        "enabled": True,
        "default_permission": "allow",
        "rules": rules,
        "subjects": [{"id": user, "usernames": [user]}],
        "policies": [{"id": user, "rules": [r["id"] for r in rules], "subjects": [user]}],
    }


if __name__ == "__main__":  # print the block of a profile: secure (the default) or password
    block = client_denials() if sys.argv[1:] == ["password"] else access_control("cert_common_names")
    print(json.dumps(block, indent=2))
