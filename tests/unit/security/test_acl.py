"""The access-control rules (components/security/acl.py): the profiles hold what acl.py renders; who may do the
three guarded things."""

from __future__ import annotations

import json

import zenoh

from opportune.components.runtime.session import config_path
from opportune.components.security.acl import access_control, client_denials, table_grants, with_roles_table
from tests.conftest import ROOT


def _acl(profile: str) -> dict:
    text = config_path(profile).read_text()
    for placeholder in ("{credentials}", "{name}", "{password}"):
        text = text.replace(placeholder, "x")
    return _without_nulls(json.loads(zenoh.Config.from_json5(text).get_json("access_control")))


def _without_nulls(value):  # noqa: ANN001, ANN202 (Zenoh fills the fields a file leaves out with null)
    if isinstance(value, dict):
        return {k: _without_nulls(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [_without_nulls(v) for v in value]
    return value


def test_the_profiles_hold_the_rules_acl_py_renders():
    assert _acl("secure") == access_control("cert_common_names")
    assert _acl("password") == client_denials()
    # every peer kind has its grants: a new kind without them would be cut off under deny
    from opportune.components.launcher.deployment import MODULES

    assert set(MODULES) <= set(table_grants())


def test_docs_security_md_shows_the_roles_as_the_rules_grant_them():
    """The page's table was written by hand once and fell behind the topic table (no data/log, no
    schema/*, an observer said to read less than it may): it is made from the grants now."""
    doc = (ROOT / "docs" / "security.md").read_text(encoding="utf-8")
    assert with_roles_table(doc) == doc, "run: python -m opportune.components.security.acl"
    assert "| `observer` |  | `data/status/*`, `data/pool`" in doc  # the rows are there, not an empty table


def test_the_grants_say_who_may_do_the_three_guarded_things():
    grants = table_grants()

    def holders(what: str, key: str) -> set[str]:
        return {name for name, g in grants.items() if f"opportune/*/{key}" in getattr(g, what)}

    assert holders("serves", "srv/user") == {"user", "fleet"}  # a fleet is the user layer of its namespace
    assert holders("publishes", "data/command") == {"task"}
    assert holders("serves", "srv/solve") == {"scheduler"}
    # the user layer's service, and the launcher's clock (read-only: to say times of day)
    assert grants["client"].asks == ["opportune/*/srv/user", "opportune/*/srv/clock"]
    assert grants["client"].subscribes == ["opportune/*/data/status/*"]
    assert "opportune/*/data/state" not in grants["client"].subscribes  # a client never reads the robot
