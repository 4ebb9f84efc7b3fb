"""Finding a running deployment from its state file (components/launcher/discovery.py), with no Zenoh."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from opportune.components.errors import InputError
from opportune.components.launcher.discovery import Running, Unreachable, resolve, running, write_state


def state(deployment: str, robot: str, port: int, pid: int | None = None, **more: object) -> Running:
    return Running(
        deployment=deployment,
        source=f"{deployment}.toml",
        robot=robot,
        robots=[robot, *more.pop("robots", [])],  # type: ignore[misc]
        endpoint=f"tcp/127.0.0.1:{port}",
        pid=pid or os.getpid(),
        epoch=1000.0,
        speed=60.0,
        timezone="Europe/Madrid",
        origin=1000.0,
        started=float(port),
        **more,  # type: ignore[arg-type]
    )


@pytest.fixture
def folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    for name in ("OPPORTUNE_CONNECT", "OPPORTUNE_ROBOT"):
        monkeypatch.delenv(name, raising=False)
    return tmp_path


def test_one_running_deployment_is_found_with_nothing_said(folder):
    write_state(state("office", "unit-r1", 41001), folder)
    target = resolve(folder=folder, ask=None)
    assert (target.robot, target.connect) == ("unit-r1", ["tcp/127.0.0.1:41001"])
    assert target.day is not None and target.day.timezone == "Europe/Madrid"


def test_two_running_deployments_are_never_guessed_between(folder):
    write_state(state("office", "unit-r1", 41001), folder)
    write_state(state("demo", "unit-r2", 41002), folder)
    with pytest.raises(InputError) as info:
        resolve(folder=folder, ask=None)
    [error] = info.value.errors
    assert error.code == "ambiguous_deployment" and not isinstance(info.value, Unreachable)
    assert (
        "office (robot unit-r1, tcp/127.0.0.1:41001" in error.detail and "demo (robot unit-r2" in error.detail
    )
    # said which: by deployment, by robot, or by answering the question
    assert resolve(deployment="demo", folder=folder, ask=None).robot == "unit-r2"
    assert resolve(robot="unit-r1", folder=folder, ask=None).connect == ["tcp/127.0.0.1:41001"]
    assert resolve(folder=folder, ask=lambda c: c[1]).robot == "unit-r2"


def test_a_fleets_robots_find_the_fleets_deployment(folder):
    write_state(state("fleet", "unit-fleet", 41003, robots=["unit-a", "unit-b"]), folder)
    assert resolve(robot="unit-b", folder=folder, ask=None).connect == ["tcp/127.0.0.1:41003"]
    assert resolve(robot="unit-b", folder=folder, ask=None).robot == "unit-b"


def test_the_environment_overrides_and_an_endpoint_alone_is_taken_as_given(folder, monkeypatch):
    write_state(state("office", "unit-r1", 41001), folder)
    write_state(state("demo", "unit-r2", 41002), folder)
    monkeypatch.setenv("OPPORTUNE_ROBOT", "unit-r2")
    assert resolve(folder=folder, ask=None).connect == ["tcp/127.0.0.1:41002"]
    monkeypatch.setenv("OPPORTUNE_CONNECT", "tcp/127.0.0.1:41001")
    target = resolve(folder=folder, ask=None)  # the endpoint wins; the robot is still the environment's
    assert (target.connect, target.robot, target.running) == (["tcp/127.0.0.1:41001"], "unit-r2", None)
    monkeypatch.delenv("OPPORTUNE_ROBOT")
    target = resolve(folder=folder, ask=None)  # the endpoint's state file fills in the robot and the day
    assert target.robot == "unit-r1" and target.day is not None


def test_nothing_running_is_unreachable_and_says_how_to_start_one(folder):
    with pytest.raises(Unreachable, match="opportune up office"):
        resolve(folder=folder, ask=None)
    with pytest.raises(Unreachable, match="deployment office is not running here"):
        resolve(deployment="office", folder=folder, ask=None)


def test_a_state_file_whose_launcher_is_gone_is_ignored_and_removed(folder):
    # a pid above the kernel's largest is never a running process (no process is started to find one)
    dead = int(Path("/proc/sys/kernel/pid_max").read_text()) + 1
    path = write_state(state("office", "unit-gone", 41009, pid=dead), folder)
    assert running(folder) == [] and not path.exists()


def test_a_robot_name_no_key_can_hold_in_the_environment_is_bad_input_naming_it(monkeypatch, tmp_path):
    """``OPPORTUNE_ROBOT=a:b``: checked as ``--robot`` is (``up`` and ``demo`` ended in a ValueError
    traceback out of the key builder)."""
    import pytest

    from opportune.components.errors import InputError
    from opportune.components.launcher.discovery import resolve, robot_from_env

    monkeypatch.setenv("OPPORTUNE_ROBOT", "a:b")
    for call in (robot_from_env, lambda: resolve(folder=tmp_path)):
        with pytest.raises(InputError) as exc:
            call()
        [error] = exc.value.errors
        assert error.where == "$OPPORTUNE_ROBOT" and "'a:b'" in error.detail
    monkeypatch.setenv("OPPORTUNE_ROBOT", "r7")
    assert robot_from_env() == "r7"


@pytest.mark.parametrize(
    ("value", "said"),
    [("nonsense", "'nonsense' is not a Zenoh endpoint"), ("tcp/127.0.0.1:99999", "port '99999' is not 1 to 65535"),
     ("tcp/127.0.0.1:7447, tcp/10.0.0.1", "'tcp/10.0.0.1': give HOST:PORT")],
)  # fmt: skip
def test_an_endpoint_that_cannot_be_one_in_the_environment_is_bad_input_naming_it(value, said, monkeypatch, folder):
    """``OPPORTUNE_CONNECT=nonsense``: checked as ``--connect`` is (it went to Zenoh unchecked)."""
    from opportune.components.errors import InputError

    monkeypatch.setenv("OPPORTUNE_CONNECT", value)
    with pytest.raises(InputError) as exc:
        resolve(folder=folder, ask=None)
    [error] = exc.value.errors
    assert error.where == "$OPPORTUNE_CONNECT" and said in error.detail, error.detail
    monkeypatch.setenv("OPPORTUNE_CONNECT", "tcp/127.0.0.1:41001,tcp/[::1]:41002")
    assert resolve(folder=folder, ask=None).connect == ["tcp/127.0.0.1:41001", "tcp/[::1]:41002"]


def test_client_credentials_a_profile_does_not_read_are_said_not_used(folder, capsys):
    """``submit``, ``status``, ``observe``, ``dashboard``, ``foxglove`` ``--credentials DIR`` under a client
    profile that reads none (the running deployment's ``client``, or ``--zenoh client``) were taken
    silently, as ``up --credentials`` was: said now in the same warning, and the client goes on."""
    write_state(state("office", "unit-r1", 41001), folder)
    resolve(folder=folder, ask=None, credentials=str(folder))
    said = capsys.readouterr().err
    assert f"warning: --credentials {folder} is not used" in said and "'client'" in said, said
    assert "office.toml" in said, said  # whose profile: the running deployment's client_zenoh
    resolve(folder=folder, ask=None, profile="client", credentials=str(folder))
    assert "'client' (--zenoh) reads no credentials" in capsys.readouterr().err
    resolve(connect=["tcp/127.0.0.1:41002"], folder=folder, ask=None, deployment="office", credentials="x")
    assert "--credentials x is not used" in capsys.readouterr().err  # no state file: the file's profile
    resolve(folder=folder, ask=None)  # none given: nothing to say
    resolve(folder=folder, ask=None, profile="secure-client", credentials=str(folder))  # read by the profile
    write_state(state("office-secure", "unit-r3", 41003, client_zenoh="secure-client"), folder)
    resolve(robot="unit-r3", folder=folder, ask=None, credentials=str(folder))
    assert capsys.readouterr().err == ""
