"""A launch over hosts (components/launcher/launch.py): who owns the mission clock, an unknown host, a secure
profile over hosts refused (no process is started)."""

from __future__ import annotations

import pytest

from opportune.components.errors import InputError
from opportune.components.launcher.deployment import find_deployment, load_deployment
from opportune.components.launcher.launch import Launch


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
