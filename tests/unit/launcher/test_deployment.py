"""Deployment files (components/launcher/deployment.py): every peer's config checked, restart policies, layer
entries, hosts, records, each fault with the file and the place."""

from __future__ import annotations

from pathlib import Path

import msgspec
import pytest

from opportune.components.errors import InputError
from opportune.components.fleet.peer import FleetConfig
from opportune.components.launcher.deployment import find_deployment, load_deployment, peer_config
from opportune.components.navigation.peer import NavigationConfig
from opportune.components.runtime.config import decode_config
from opportune.components.subtask.peer import SubtaskConfig
from tests.conftest import ROOT


def _write(tmp_path: Path, peer: str) -> Path:
    path = tmp_path / "d.toml"
    path.write_text(f'robot = "r"\nrecord = false\n[[peers]]\n{peer}\n')
    return path


def test_a_peers_own_restart_policy_survives_loading(tmp_path):
    f = tmp_path / "d.toml"
    f.write_text(
        '[[peers]]\nname = "s"\nkind = "scheduler"\nrestart = "on-failure"\n[[peers]]\nname = "u"\nkind = "user"\n'
    )
    d = load_deployment(f)
    policy = {p.name: d.restart_policy(p) for p in d.file.peers}
    assert policy == {"recorder": "no", "s": "on-failure", "u": "no"}


# -- the deployment file -----------------------------------------------------------
def test_a_fleet_file_gives_each_peer_its_robot(tmp_path):
    from opportune.components.launcher.deployment import DeploymentError, load_deployment, peer_config
    from tests.conftest import ROOT

    d = load_deployment(ROOT / "deploy" / "fleet.toml")
    labels = [p.label for p in d.file.peers]
    assert {"r1/task", "r2/task", "r3/task", "user", "recorder"} <= set(labels) and len(labels) == 14
    fleet = next(p for p in d.file.peers if p.kind == "fleet")
    assert peer_config(d, fleet, hub=1, speed=1).robot == "fleet"  # the file's namespace
    r2 = next(p for p in d.file.peers if p.label == "r2/subtask")
    config = peer_config(d, r2, hub=1, speed=1, robot="renamed")  # --robot renames the fleet's only
    assert isinstance(config, SubtaskConfig)
    assert config.robot == "r2" and config.name == "subtask" and config.start == "Lab"
    twice = tmp_path / "twice.toml"
    twice.write_text(
        'robot = "f"\nrecord = false\n'
        '[[peers]]\nrobot = "r1"\nname = "task"\nkind = "task"\n'
        '[[peers]]\nname = "task"\nkind = "task"\n'  # the file's own robot: another peer
        '[[peers]]\nrobot = "r1"\nname = "task"\nkind = "task"\nrestart = "on-failure"\n'
    )
    with pytest.raises(DeploymentError) as err:
        load_deployment(twice)
    assert [e.code for e in err.value.errors] == ["duplicate_peer"] and "peers[2]" in err.value.errors[
        0
    ].where
    kept = tmp_path / "kept.toml"
    kept.write_text(
        'record = false\n[[peers]]\nrobot = "r1"\nname = "task"\nkind = "task"\nrestart = "on-failure"\n'
    )
    peer = load_deployment(kept).file.peers[0]
    assert (peer.robot, peer.restart) == ("r1", "on-failure")  # a peer's own settings survive loading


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


def test_a_layer_entry_runs_its_module_with_its_keys(tmp_path):
    d = load_deployment(ROOT / "deploy" / "navigation.toml")
    (nav,) = d.file.peers
    assert nav.kind == "layer" and nav.module_name() == "opportune.components.navigation.peer"
    config = peer_config(d, nav, hub=0, speed=60)
    assert isinstance(config, NavigationConfig)
    assert config.keys == {"above": "data/nav/goal", "up": "data/nav/pose"} and config.step_s == 5
    # a built-in layer takes keys the same way
    path = _write(tmp_path, 'name = "subtask"\nkind = "subtask"\nkeys = { below = "data/legs/goal" }')
    (sub,) = load_deployment(path).file.peers
    built = peer_config(load_deployment(path), sub, hub=0, speed=1)
    assert isinstance(built, SubtaskConfig) and built.keys == {"below": "data/legs/goal"}


@pytest.mark.parametrize(
    ("entry", "code", "where"),
    [
        ('name = "nav"\nkind = "layer"', "no_module", "peers[0].module"),
        ('name = "nav"\nkind = "layer"\nmodule = "no.such.module"', "unknown_module", "peers[0].module"),
        ('name = "nav"\nkind = "layer"\nmodule = "opportune.schemas.keys"', "not_a_layer", "peers[0].module"),
        ('name = "subtask"\nkind = "subtask"\nmodule = "no.such.robot"', "unknown_module", "peers[0].module"),
        (
            'name = "nav"\nkind = "layer"\nmodule = "opportune.components.navigation.peer"\nkeys = { side = "x" }',
            "invalid_field",
            "peers[0].config",
        ),
    ],
)
def test_a_bad_layer_entry_stops_the_launch_with_the_place(tmp_path, entry, code, where):
    with pytest.raises(InputError) as err:  # a DeploymentError, or the config's own
        load_deployment(_write(tmp_path, entry))
    (error,) = err.value.errors
    assert error.code == code and where in error.where, error


def test_every_deployment_records_unless_told_not_to(tmp_path):
    from opportune.components.domain.files import builtin
    from opportune.components.launcher.deployment import load_deployment

    d = load_deployment(builtin("demo.toml"))  # the installed copy: a checkout's path is a path
    assert d.file.peers[0].kind == "recorder"  # first up, last down
    assert d.file.peers[0].config["deployment"] == "demo"  # a built-in by its name: no path of this machine
    off = tmp_path / "off.toml"
    off.write_text('record = false\n[[peers]]\nname = "scheduler"\nkind = "scheduler"\n')
    assert [p.kind for p in load_deployment(off).file.peers] == ["scheduler"]


def test_the_demo_deployment_checks_every_peer_config(tmp_path):
    demo = find_deployment("demo")
    layers = [p.kind for p in demo.file.peers if p.kind != "recorder"]  # a recorder may join
    assert layers == ["scheduler", "subtask", "task", "user", "world"]
    task = next(p for p in demo.file.peers if p.kind == "task")
    cfg = peer_config(demo, task, hub=7000, speed=100)
    assert cfg.connect == ["tcp/127.0.0.1:7000"] and cfg.speed == 100 and cfg.robot == "demo"
    bad = tmp_path / "bad.toml"
    bad.write_text(
        'robot = "x"\n[[peers]]\nname = "task"\nkind = "task"\nconfig = { options = { gap = "big" } }\n'
    )
    with pytest.raises(InputError) as exc:
        load_deployment(bad)
    assert str(bad) in str(exc.value) and "gap" in str(exc.value)
    dup = tmp_path / "dup.toml"
    dup.write_text('[[peers]]\nname = "a"\nkind = "user"\n[[peers]]\nname = "a"\nkind = "task"\n')
    with pytest.raises(InputError, match="duplicate_peer"):
        load_deployment(dup)


def test_the_shipped_secure_deployments_load_with_their_restart_policy():
    for name in ("office-secure", "office-password"):
        d = find_deployment(name)
        assert d.file.zenoh in ("secure", "password") and d.file.client_zenoh.endswith("-client")
        assert d.credentials().endswith("deploy/credentials")
        assert all(d.restart_policy(p) == "on-failure" for p in d.file.peers)


@pytest.mark.parametrize(
    ("peer", "where"),
    [
        ('name = "subtask"\nkind = "subtask"\nconfig = { map = "office", start = "Hoem" }', "peers[0].config.start"),
        ('name = "nav"\nkind = "layer"\nmodule = "opportune.components.navigation.peer"\nconfig = { start = "Hoem" }',
         "peers[0].config.start"),
    ],
)  # fmt: skip
def test_a_start_that_is_no_location_of_the_map_stops_the_load_with_its_place(tmp_path, peer, where):
    """Said when the file is read (exit 2, nothing started), not by the peer once the others run."""
    with pytest.raises(InputError) as exc:
        load_deployment(_write(tmp_path, peer))
    [error] = exc.value.errors
    assert error.code == "unknown_location" and error.where.endswith(where) and "'Hoem'" in error.detail, error
    # a start of the map, or none (a navigation layer attached under a running robot), loads
    load_deployment(_write(tmp_path, peer.replace("Hoem", "Lab")))
    load_deployment(_write(tmp_path, 'name = "nav"\nkind = "layer"\nmodule = "opportune.components.navigation.peer"'))


@pytest.mark.parametrize(
    ("text", "where"),
    [('robot = "a:b"\nrecord = false\n[[peers]]\nname = "user"\nkind = "user"\n', "robot"),
     ('robot = "r"\nrecord = false\n[[peers]]\nname = "us:er"\nkind = "user"\n', "peers[0].name")],
)  # fmt: skip
def test_a_robot_or_peer_name_that_cannot_be_in_a_key_is_refused_naming_it(tmp_path, text, where):
    """A ':' passes as a Name but not as a chunk of a key (opportune/<robot>/alive/<name>): the
    launch, or the peer, stopped with a traceback; the file is refused, in words, not a regex."""
    path = tmp_path / "d.toml"
    path.write_text(text)
    with pytest.raises(InputError) as exc:
        load_deployment(path)
    [error] = exc.value.errors
    assert error.code == "invalid_field" and error.where.endswith(where), error
    assert "letters, digits or _ . -" in error.detail and "regex" not in error.detail, error


def test_a_worlds_scenario_is_checked_when_the_file_is_read(tmp_path):
    """A scenario that does not load, or whose world change names a location the robot's map lacks,
    is refused with the file, the peer and the event (exit 2, nothing started): the world peer failed
    the launch once the others ran, and the subtask layer dropped such a change mid-mission."""
    (tmp_path / "broken.toml").write_text('[[events]]\nat_s = "soon"\nvip = { person = "Ivan", at = "Lobby" }\n')
    (tmp_path / "typo.toml").write_text(
        '[[events]]\nat_s = 60\nvip = { person = "Ivan", at = "Lobby" }\n'
        '[[events]]\nat_s = 300\nvip = { person = "Ivan", at = "Lobyb" }\n'
    )
    peers = ('[[peers]]\nname = "subtask"\nkind = "subtask"\nconfig = { map = "office" }\n'
             '[[peers]]\nname = "world"\nkind = "world"\nconfig = { scenario = "SCENARIO" }\n')  # fmt: skip
    for scenario, code, where in (("broken.toml", "invalid_field", "events[0].at_s"),
                                  ("typo.toml", "unknown_location", "events[1].at")):  # fmt: skip
        path = tmp_path / "d.toml"
        path.write_text('robot = "r"\nrecord = false\n' + peers.replace("SCENARIO", scenario))
        with pytest.raises(InputError) as exc:
            load_deployment(path)
        [error] = exc.value.errors
        assert error.code == code and "peers[1].config.scenario" in error.where and error.where.endswith(where), error
    assert "'Lobyb'" in error.detail and "map office" in error.detail
    load_deployment(_write(tmp_path, 'name = "world"\nkind = "world"\nconfig = { scenario = "demo" }'))  # a good one


def test_demo_scenario_given_on_the_command_line_is_checked_as_the_files_own(tmp_path):
    """``opportune demo --scenario FILE`` replaces the world's scenario after the file was read."""
    import msgspec

    from opportune.components.launcher.deployment import check_scenarios

    (tmp_path / "typo.toml").write_text('[[events]]\nat_s = 300\nseen = { person = "Bob", location = "Kitchn" }\n')
    d = find_deployment("demo", demo=True)
    peers = [msgspec.structs.replace(p, config={**p.config, "scenario": str(tmp_path / "typo.toml")})
             if p.kind == "world" else p for p in d.file.peers]  # fmt: skip
    with pytest.raises(InputError) as exc:
        check_scenarios(msgspec.structs.replace(d, file=msgspec.structs.replace(d.file, peers=peers)), "--scenario")
    [error] = exc.value.errors
    assert error.code == "unknown_location" and error.where.startswith("--scenario: ") and "'Kitchn'" in error.detail
    check_scenarios(d, "--scenario")  # the demo's own: fine


@pytest.mark.parametrize("bad", [":", "/", "*", "$", "?", "#"])
def test_a_fleet_robot_that_cannot_be_in_a_key_is_refused_naming_it_and_the_character(tmp_path, bad):
    """A fleet's ``robots`` were Names (':' passes): the file loaded and the fleet peer stopped
    with a ValueError traceback when it made the robot's keys; now the file, and the peer's own
    config, are refused by the rule of every key (schemas/keys.py, chunk), naming robot and character."""
    name = f"r{bad}2"
    path = tmp_path / "d.toml"
    path.write_text(f'robot = "fleet"\nrecord = false\n[[peers]]\nname = "user"\nkind = "fleet"\n'
                    f"config = {{ robots = ['r1', '{name}'] }}\n")  # fmt: skip
    with pytest.raises(InputError) as exc:
        load_deployment(path)
    [error] = exc.value.errors
    assert error.code == "invalid_field" and error.where.endswith("peers[0].config"), error
    assert f"robots[1]: robot {name!r}" in error.detail and f"{bad!r} cannot be in a key" in error.detail, error
    with pytest.raises(InputError, match=r"robots\[1\]: robot .* cannot be in a key"):
        decode_config(msgspec.json.encode({"robot": "fleet", "name": "user", "robots": ["r1", name]}), FleetConfig)
