"""Who may do what on the key space: the access-control rules of the secure profiles.

Zenoh's access control (``access_control`` in a profile) filters each message
on each link, on the way out (``egress``, the subject is the receiver) and on
the way in (``ingress``, the subject is the sender); every process of a
deployment loads the same rules, so a message between two processes is
checked at both ends.  The rules are derived, never written by hand:

- from the topic table (``schemas/topics.py``): each row's writers publish,
  answer or declare it, its readers subscribe to, ask or watch it, at its key
  in every robot's namespace (``opportune/*/<pattern>``).  These are the rules
  the shipped ``secure`` profile holds (a test keeps them equal), for
  peers started by hand and for the identities that are no peers (``client``,
  ``launcher``, ``observer``, ``dashboard``);
- from each peer of a deployment, by its name: the keys its roles resolve to
  (``LayerConfig.roles``).  A deployment that points a role elsewhere
  (``keys = { up = "data/robot/state" }``) gets rules for that key too, for
  that peer, so a remapped key is secured the same way.  The launcher writes
  the deployment's block to a file every process of it loads
  (:func:`deployment_block`).

A rule says what an identity *sends*:

- publishes K:  its puts on K come in; it may hear of anyone's subscribers
- subscribes K: its subscriber declarations on K come in; puts on K go out to it
- serves K:     its queryable declarations and replies on K come in; queries on K go out to it
- asks K:       its queries on K come in; queryables and replies on K go out to it

and everything else is denied (``default_permission: "deny"``).  So only the
user layer (or a fleet) takes requests from outside (a client may ask
``srv/user`` only), only the task layer commands the robot (``data/command``),
only the scheduler answers solves (``srv/solve``); a client reads task
statuses, never the robot's state.  A subject is a certificate's common name
(``secure``) or a user name.  The ``password`` profile cannot use these (see
:func:`client_denials`).

    python -m opportune.components.security.acl            # re-render the shipped profiles' blocks
                                                           # and docs/security.md's table of roles
    python -m opportune.components.security.acl --print    # only print the two blocks
"""

from __future__ import annotations

import json
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from opportune.schemas.keys import ROOT
from opportune.schemas.topics import EVERYONE, TOPICS, Role, key_matches

ROBOTS = f"{ROOT}/*/"  # every robot's namespace: one profile serves a fleet
ALIVE = f"{ROBOTS}alive/*"
ANY = f"{ROBOTS}**"
# The recorder subscribes to a whole namespace (opportune/<robot>/**), one
# declaration for every row: its rule is that, whatever the rows say.
WHOLE_NAMESPACE: tuple[Role, ...] = ("recorder",)


@dataclass
class Grants:
    """What one identity may send, as key expressions."""

    publishes: list[str] = field(default_factory=list)
    subscribes: list[str] = field(default_factory=list)
    serves: list[str] = field(default_factory=list)
    asks: list[str] = field(default_factory=list)
    token: bool = False  # declares a liveliness token (a peer); clients only watch them

    def add(self, what: str, key: str) -> None:
        keys: list[str] = getattr(self, what)
        if key not in keys:
            keys.append(key)


_FROM_USE = {"publish": "publishes", "subscribe": "subscribes", "answer": "serves", "ask": "asks"}


def table_grants() -> dict[str, Grants]:
    """Every identity's grants from the topic table's writers and readers."""
    grants: dict[str, Grants] = {role: Grants() for role in EVERYONE}
    for topic in TOPICS:
        key = ROBOTS + topic.pattern
        if topic.kind == "liveliness":
            for role in topic.writers:
                grants[role].token = True
            continue
        write, read = ("publishes", "subscribes") if topic.kind == "publication" else ("serves", "asks")
        for role in topic.writers:
            grants[role].add(write, key)
        for role in topic.readers:
            if not (role in WHOLE_NAMESPACE and topic.kind == "publication"):
                grants[role].add(read, key)
    for role in WHOLE_NAMESPACE:
        grants[role].subscribes.insert(0, ANY)
    return grants


def peer_grants(uses: Iterable[tuple[str, str]], base: Grants | None = None) -> Grants:
    """A peer's grants from its roles' resolved keys, on top of ``base`` (its kind's, from the table)."""
    grants = Grants(
        publishes=list(base.publishes), subscribes=list(base.subscribes), serves=list(base.serves),
        asks=list(base.asks), token=True,
    ) if base is not None else Grants(token=True)  # fmt: skip
    for how, key in uses:
        if how in _FROM_USE and not _covered(key, getattr(grants, _FROM_USE[how])):
            grants.add(_FROM_USE[how], key)
    return grants


def _covered(key: str, granted: list[str]) -> bool:
    """``key`` is one of ``granted`` already, or under the robots' wildcard form of one."""
    if key in granted:
        return True
    parts = key.split("/", 2)
    return len(parts) == 3 and parts[0] == "opportune" and f"{ROBOTS}{parts[2]}" in granted


Flow = Literal["ingress", "egress"]


def _rule(rule_id: str, flow: Flow, messages: list[str], keys: list[str]) -> dict[str, Any]:
    return {"id": rule_id, "permission": "allow", "flows": [flow], "messages": messages, "key_exprs": keys}


def rules_of(name: str, g: Grants) -> list[dict[str, Any]]:
    rules = []
    if g.publishes:
        rules.append(_rule(f"{name} publishes", "ingress", ["put", "delete"], g.publishes))
        # a publisher must hear of subscribers, however wide (the recorder's is opportune/<robot>/**):
        # learning that someone listens gives nothing away, each put is still checked on its key
        rules.append(_rule(f"{name} hears subscribers", "egress", ["declare_subscriber"], [ANY]))
    if g.subscribes:
        rules.append(_rule(f"{name} subscribes", "ingress", ["declare_subscriber"], g.subscribes))
        rules.append(_rule(f"{name} receives", "egress", ["put", "delete"], g.subscribes))
    if g.serves:
        rules.append(_rule(f"{name} serves", "ingress", ["declare_queryable", "reply"], g.serves))
        rules.append(_rule(f"{name} is asked", "egress", ["query"], g.serves))
    if g.asks:
        rules.append(_rule(f"{name} asks", "ingress", ["query"], g.asks))
        rules.append(_rule(f"{name} is answered", "egress", ["declare_queryable", "reply"], g.asks))
    watch = ["liveliness_query", "declare_liveliness_subscriber"]
    rules.append(_rule(f"{name} watches liveliness", "ingress", watch, [ALIVE]))
    rules.append(_rule(f"{name} sees liveliness", "egress", ["liveliness_token", *watch], [ALIVE]))
    if g.token:
        rules.append(_rule(f"{name} is alive", "ingress", ["liveliness_token"], [ALIVE]))
    return rules


def access_control(
    by: Literal["cert_common_names", "usernames"] = "cert_common_names",
    grants: Mapping[str, Grants] | None = None,
) -> dict[str, Any]:
    """The ``access_control`` block for ``grants`` (default: the table's), subjects by
    certificate common name or user name."""
    rules: list[dict[str, Any]] = []
    policies = []
    for name, g in (grants if grants is not None else table_grants()).items():
        own = rules_of(name, g)
        rules += own
        policies.append({"id": name, "rules": [r["id"] for r in own], "subjects": [name]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": [{"id": p["id"], by: [p["id"]]} for p in policies],
        "policies": policies,
    }


def uses_of(config: Any) -> list[tuple[str, str]]:
    """What a peer's config says it does, as (how, resolved key): a layer's roles, a
    recorder's subscriptions."""
    roles = getattr(config, "roles", None)
    if callable(roles):
        return [(how, key) for use, key in roles().values() for how in use.hows]
    keys = getattr(config, "keys", None)
    if isinstance(keys, list):  # the recorder: what it subscribes to
        return [("subscribe", k) for k in keys]
    return []


def deployment_grants(peers: Iterable[tuple[str, str, Iterable[tuple[str, str]]]]) -> dict[str, Grants]:
    """The table's grants, and each ``(identity, kind, uses)`` peer's on top of its kind's."""
    grants = table_grants()
    for identity, kind, uses in peers:
        base = grants.get(identity) or grants.get(kind) or grants["layer"]
        grants[identity] = peer_grants(uses, base)
    return grants


# -- the password profile ----------------------------------------------------
# Zenoh's usrpwd tells only the *accepting* end of a link who opened it (checked on
# 1.10.2: an ACL by user name on the opener's side never matches), so in a mesh
# of peers, where either end may open, an allow-list by user name would cut the
# peers off from each other.  The password profile therefore admits by password
# (no password in the dictionary: no session at all), trusts every admitted
# peer (default allow), and denies the ``client`` user what it must not do:
# clients never listen, so every client link is opened by the client and
# accepted by a peer, which knows its user name.
def not_read_by(role: Role, kind: str) -> list[str]:
    """The patterns of the table's rows of ``kind`` that ``role`` does not read (subscribe, ask)."""
    return [topic.pattern for topic in TOPICS if topic.kind == kind and role not in topic.readers]


# A layer's own topics (data/moves) have no row, so no reader is said of them: a client
# may not read any one-chunk key of data/ that no row lets it read.
OWN_TOPICS = "data/*"


def client_reads_denied() -> list[str]:
    """What a client may not read: every row it does not read, and any key of a layer's own."""
    readable = [t.pattern for t in TOPICS if t.kind == "publication" and "client" in t.readers]
    if any(key_matches(OWN_TOPICS, p) for p in readable):
        raise ValueError(f"a row a client reads is under {OWN_TOPICS}: deny the others one by one")
    rows = [p for p in not_read_by("client", "publication") if not key_matches(OWN_TOPICS, p)]
    return [OWN_TOPICS, *rows]


def client_denials(user: str = "client") -> dict[str, Any]:
    asks, reads = not_read_by("client", "queryable"), client_reads_denied()
    deny = [
        # nothing published, served or declared alive by a client
        ("publish", "ingress", ["put", "delete", "declare_queryable", "reply", "liveliness_token"], ["**"]),
        # it asks what the table lets a client ask (the user layer, the clock) and nothing else
        ("ask", "ingress", ["query"], asks),
        ("be answered", "egress", ["reply"], asks),
        # it reads what the table lets a client read (statuses) and nothing else
        ("read", "egress", ["put", "delete"], reads),
    ]
    rules = []
    for what, flow, messages, keys in deny:
        rule = _rule(f"{user} may not {what}", flow, messages, [ROBOTS + k for k in keys])  # type: ignore[arg-type]
        rule["permission"] = "deny"
        rules.append(rule)
    return {
        "enabled": True,
        "default_permission": "allow",
        "rules": rules,
        "subjects": [{"id": user, "usernames": [user]}],
        "policies": [{"id": user, "rules": [r["id"] for r in rules], "subjects": [user]}],
    }


TABLE_BEGIN = "<!-- roles: begin (made by python -m opportune.components.security.acl) -->\n"
TABLE_END = "<!-- roles: end -->"


def roles_table() -> str:
    """The table's grants as a Markdown table, a row per identity, keys without ``opportune/*/``."""

    def keys(of: list[str]) -> str:
        return ", ".join(f"`{k.removeprefix(ROBOTS) if k != ANY else k}`" for k in of)

    rows = ["| role | publishes | subscribes | serves | asks | token |", "|---|---|---|---|---|---|"]
    for role, g in table_grants().items():
        cells = [keys(g.publishes), keys(g.subscribes), keys(g.serves), keys(g.asks), "yes" if g.token else ""]
        rows.append(f"| `{role}` | " + " | ".join(cells) + " |")
    return "\n".join(rows) + "\n"


def with_roles_table(doc: str) -> str:
    """A doc's text with the table between its markers made anew from the grants."""
    if TABLE_BEGIN not in doc or TABLE_END not in doc:
        raise ValueError(f"the doc has no {TABLE_BEGIN.strip()} ... {TABLE_END} markers")
    head, rest = doc.split(TABLE_BEGIN, 1)
    return head + TABLE_BEGIN + roles_table() + TABLE_END + rest.split(TABLE_END, 1)[1]


def rendered(text: str, block: dict[str, Any]) -> str:
    """A profile's text with its ``access_control: {...}`` block replaced by ``block``, one rule a line."""
    start = text.index("  access_control: {")
    end = text.index("\n  },\n", start) + len("\n  },\n")
    lines = ["  access_control: {", f"    enabled: {json.dumps(block['enabled'])},",
             f"    default_permission: {json.dumps(block['default_permission'])},"]  # fmt: skip
    for part in ("rules", "subjects", "policies"):
        lines.append(f"    {part}: [")
        lines += [f"      {json.dumps(item)}," for item in block[part]]
        lines.append("    ],")
    return text[:start] + "\n".join(lines) + "\n  },\n" + text[end:]


if __name__ == "__main__":  # re-render the shipped profiles' blocks (--print: only print them)
    from opportune.components.domain.files import builtin

    for profile, block in (("secure", access_control("cert_common_names")), ("password", client_denials())):
        if "--print" in sys.argv:
            print(f"// {profile}\n{json.dumps(block, indent=2)}")
            continue
        path = builtin(f"zenoh/{profile}.json5")
        path.write_text(rendered(path.read_text(encoding="utf-8"), block), encoding="utf-8")
        print(f"rendered {path}")
    doc = Path(__file__).resolve().parents[2] / "docs" / "security.md"  # in a checkout only
    if "--print" not in sys.argv and doc.is_file():
        doc.write_text(with_roles_table(doc.read_text(encoding="utf-8")), encoding="utf-8")
        print(f"rendered the table of roles in {doc}")
