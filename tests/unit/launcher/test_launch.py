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


def test_a_config_the_launch_cannot_make_is_bad_input_before_any_session_opens(tmp_path, monkeypatch):
    """Every peer's config is made before the launcher's session opens: raised after it, a bad one
    (here a speed a program gives, which the command line now refuses) left a Zenoh callback thread
    alive and the process never ended, SIGTERM included."""
    path = tmp_path / "one.toml"
    path.write_text('record = false\n[[peers]]\nname = "scheduler"\nkind = "scheduler"\n')
    launch = Launch(load_deployment(path), speed=-5.0, echo=None)

    def no_session() -> None:
        raise AssertionError("a session was opened for a launch whose configs do not check")

    monkeypatch.setattr(launch, "_open_session", no_session)
    with pytest.raises(InputError) as exc:
        launch.start()
    assert exc.value.errors[0].where.endswith("speed") and launch.session is None and not launch.peers


def test_credentials_a_profile_does_not_read_are_said_not_used(tmp_path, capsys):
    plain = tmp_path / "plain.toml"
    plain.write_text('record = false\n[[peers]]\nname = "user"\nkind = "user"\n')
    Launch(load_deployment(plain), credentials=str(tmp_path), echo=None)
    said = capsys.readouterr().err
    assert f"--credentials {tmp_path} is not used" in said and "'peer'" in said and str(plain) in said
    Launch(load_deployment(plain), echo=None)  # none asked for: nothing to say
    secure = tmp_path / "secure.toml"
    secure.write_text('record = false\nzenoh = "secure"\n[[peers]]\nname = "user"\nkind = "user"\n')
    Launch(load_deployment(secure), credentials=str(tmp_path), echo=None)  # read by the profile
    assert capsys.readouterr().err == ""
