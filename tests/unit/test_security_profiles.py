"""The security profiles as files: the rules rendered in sync, placeholders filled
with one identity's credentials (or a clear error), and ``opportune certs``."""

from __future__ import annotations

import json
import stat

import pytest
import zenoh
from cryptography import x509

from opportune.components.cli import main
from opportune.components.errors import InputError
from opportune.components.launcher.deployment import find_deployment
from opportune.components.runtime.session import config_path, scheme, zenoh_config
from opportune.components.security.acl import access_control, client_denials, table_grants
from opportune.components.security.certs import DEFAULT_NAMES, make_credentials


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


def test_certs_makes_a_ca_a_certificate_per_name_and_private_files(tmp_path, capsys):
    assert main(["certs", str(tmp_path / "c")]) == 0
    folder = tmp_path / "c"
    for name in DEFAULT_NAMES:
        cert = x509.load_pem_x509_certificate((folder / f"{name}.pem").read_bytes())
        assert cert.subject.get_attributes_for_oid(x509.NameOID.COMMON_NAME)[0].value == name
        assert stat.S_IMODE((folder / f"{name}.key").stat().st_mode) == 0o600
    assert stat.S_IMODE((folder / "users.txt").stat().st_mode) == 0o600
    assert main(["certs", str(folder)]) == 2  # a second CA would orphan the first one's certificates
    assert "credentials_exist" in capsys.readouterr().err


def test_a_profile_is_filled_with_one_identitys_credentials(tmp_path):
    make_credentials(tmp_path, names=["task", "client"])
    conf = zenoh_config("secure", credentials=str(tmp_path), identity="task")
    assert json.loads(conf.get_json("transport/link/tls/listen_certificate")) == str(tmp_path / "task.pem")
    conf = zenoh_config("password-client", credentials=str(tmp_path), identity="client")
    users = dict(line.split(":", 1) for line in (tmp_path / "users.txt").read_text().splitlines())
    assert json.loads(conf.get_json("transport/auth/usrpwd/password")) == users["client"]
    assert scheme("secure") == "tls" and scheme("peer") == "tcp"


@pytest.mark.parametrize(
    ("credentials", "identity", "code", "where"),
    [
        ("", "task", "missing_credentials", "secure.json5"),
        ("{dir}", "mallory", "missing_credentials", "mallory.pem"),
    ],
)
def test_missing_credentials_stop_the_process_with_the_file(tmp_path, credentials, identity, code, where):
    make_credentials(tmp_path, names=["task"])
    with pytest.raises(InputError) as info:
        zenoh_config("secure", credentials=credentials.format(dir=tmp_path), identity=identity)
    assert info.value.errors[0].code == code and info.value.errors[0].where.endswith(where)


def test_an_unknown_user_has_no_password(tmp_path):
    make_credentials(tmp_path, names=["task"])
    (tmp_path / "client.pem").write_text("")  # only the password is missing
    with pytest.raises(InputError) as info:
        zenoh_config("password-client", credentials=str(tmp_path), identity="client")
    assert info.value.errors[0].code == "unknown_identity"


def test_the_shipped_secure_deployments_load_with_their_restart_policy():
    for name in ("office-secure", "office-password"):
        d = find_deployment(name)
        assert d.file.zenoh in ("secure", "password") and d.file.client_zenoh.endswith("-client")
        assert d.credentials().endswith("deploy/credentials")
        assert all(d.restart_policy(p) == "on-failure" for p in d.file.peers)
