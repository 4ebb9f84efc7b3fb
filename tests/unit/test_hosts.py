"""A deployment file spread over hosts: which launcher starts which peer,
who owns the mission clock, and the faults of a [hosts] table, each with its
place (no Zenoh here: see tests/integration/test_multihost.py)."""

from __future__ import annotations

import pytest

from opportune.components.errors import InputError
from opportune.components.launcher.deployment import find_deployment, load_deployment
from opportune.components.launcher.launch import Launch
from opportune.components.runtime.session import zenoh_config


def test_the_multihost_deployment_puts_each_peer_on_its_host():
    d = find_deployment("multihost")
    assert d.clock_host == "base"
    assert {h: [p.name for p in d.peers_on(h)] for h in d.file.hosts} == {
        "base": ["recorder", "scheduler", "task", "user"],  # the recorder joins the clock's host
        "robot": ["subtask"],
        "world": ["world"],
    }
    assert len(d.peers_on(None)) == len(d.file.peers)  # without --host: every peer, on this machine
    assert all(h.connect == ["tcp/10.77.0.1:7447"] for h in d.file.hosts.values())


def test_without_a_clock_flag_the_first_host_owns_the_clock(tmp_path):
    path = tmp_path / "two.toml"
    path.write_text(
        "record = false\n[hosts.b]\n[hosts.a]\n"
        '[[peers]]\nname = "scheduler"\nkind = "scheduler"\nhost = "a"\n'
        '[[peers]]\nname = "user"\nkind = "user"\nhost = "b"\n'
    )
    d = load_deployment(path)
    assert d.clock_host == "b"
    launch_a = Launch(d, host="a", connect=["tcp/127.0.0.1:1"], echo=None)
    assert [p.name for p in launch_a.specs] == ["scheduler"] and not launch_a.owns_clock
    assert launch_a.connect == ["tcp/127.0.0.1:1"]  # --connect over the file's
    assert Launch(d, host="b", echo=None).owns_clock
    assert not Launch(d, host="b", epoch=1.0e9, echo=None).owns_clock  # --epoch: nobody waits


@pytest.mark.parametrize(
    ("text", "code", "where"),
    [
        ('[hosts.base]\n[[peers]]\nname = "user"\nkind = "user"\nhost = "bsae"\n', "unknown_host", "peers[0].host"),
        ('[hosts.base]\n[[peers]]\nname = "user"\nkind = "user"\n', "missing_host", "peers[0]"),
        ('[[peers]]\nname = "user"\nkind = "user"\nhost = "base"\n', "unknown_host", "peers[0].host"),
        ('[hosts.a]\nclock = true\n[hosts.b]\nclock = true\n[[peers]]\nname = "user"\nkind = "user"\nhost = "a"\n',
         "two_clocks", "hosts"),
        ('[hosts.a]\nconect = []\n[[peers]]\nname = "user"\nkind = "user"\nhost = "a"\n', "invalid_field",
         "conect"),  # msgspec names a table's entry hosts[...]
    ],
)  # fmt: skip
def test_a_bad_hosts_table_is_bad_input_with_its_place(tmp_path, text, code, where):
    path = tmp_path / "bad.toml"
    path.write_text("record = false\n" + text)
    with pytest.raises(InputError) as exc:
        load_deployment(path)
    message = str(exc.value)
    assert code in message and where in message and str(path) in message, message


def test_an_unknown_host_on_the_command_line_is_bad_input():
    with pytest.raises(InputError, match="no host 'rbot'.*base, robot, world"):
        Launch(find_deployment("multihost"), host="rbot", echo=None)


def test_a_security_profile_over_hosts_is_refused_saying_why(tmp_path):
    path = tmp_path / "secure.toml"
    path.write_text(
        'record = false\nzenoh = "secure"\n[hosts.a]\n[[peers]]\nname = "user"\nkind = "user"\nhost = "a"\n'
    )
    with pytest.raises(InputError, match="plain TCP so far.*'secure' uses tls"):
        Launch(load_deployment(path), host="a", echo=None)


def test_the_router_and_host_profiles_retry_and_notice_a_cut_soon():
    router, host = zenoh_config("router"), zenoh_config("host", connect=["tcp/10.0.0.1:7447"])
    assert router.get_json("mode") == '"router"' and host.get_json("mode") == '"router"'
    assert host.get_json("connect/timeout_ms") == "-1"  # never give up on the router
    assert '"period_max_ms":1000' in host.get_json("connect/retry").replace(" ", "")
    for conf in (router, host):
        assert conf.get_json("transport/link/tx/lease") == "2000"
