"""Profiles filled with one identity's credentials (components/security/profile.py), or a clear error."""

from __future__ import annotations

import json

import pytest

from opportune.components.errors import InputError
from opportune.components.runtime.session import scheme, zenoh_config
from opportune.components.security.certs import make_credentials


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
