"""A deployment file's [robots] template: expanded into the peers a file would
list by hand, checked the same way, each fault with the file and the place."""

from __future__ import annotations

import pytest

from opportune.components.errors import InputError
from opportune.components.launcher.deployment import load_deployment, peer_config
from opportune.components.subtask.peer import SubtaskConfig
from tests.conftest import ROOT

PEERS = """
[[robots.peers]]
name = "scheduler"
kind = "scheduler"
[[robots.peers]]
name = "subtask"
kind = "subtask"
config = { map = "office" }
[[robots.peers]]
name = "task"
kind = "task"
[[robots.peers]]
name = "user"
kind = "user"
"""


FLEET = '[[peers]]\nname = "user"\nkind = "fleet"\n'


def write(tmp_path, text: str):
    path = tmp_path / "fleet.toml"
    path.write_text('robot = "f"\nrecord = false\n' + text)
    return path


def faults(path) -> list[tuple[str, str]]:
    with pytest.raises(InputError) as err:
        load_deployment(path)
    return [(e.code, e.where) for e in err.value.errors]


def test_a_count_expands_into_the_peers_a_file_would_list(tmp_path):
    path = write(
        tmp_path, FLEET + '[robots]\ncount = 10\nprefix = "q"\nstarts = ["Home", "Lab", "MailRoom"]\n' + PEERS
    )
    d = load_deployment(path)
    labels = [p.label for p in d.file.peers]
    assert len(labels) == 41 and labels[:4] == ["q1/scheduler", "q1/subtask", "q1/task", "q1/user"]
    assert labels[-1] == "user"  # the fleet layer starts last
    starts = {p.robot: p.config["start"] for p in d.file.peers if p.kind == "subtask"}
    assert starts["q1"] == "Home" and starts["q2"] == "Lab" and starts["q4"] == "Home"  # cycled
    fleet = d.file.peers[-1]
    assert fleet.config["robots"] == [f"q{k}" for k in range(1, 11)]  # the fleet takes the template's robots
    config = peer_config(d, next(p for p in d.file.peers if p.label == "q7/subtask"), hub=1, speed=1)
    assert isinstance(config, SubtaskConfig)
    assert (config.robot, config.name, config.start) == ("q7", "subtask", "Home")


def test_the_same_as_listing_the_robots_by_hand():
    by_hand = load_deployment(ROOT / "tests" / "fixtures" / "fleet.toml")
    shipped = load_deployment(ROOT / "deploy" / "fleet.toml")  # a template
    robots = lambda d: [(p.label, p.kind, p.config.get("start")) for p in d.file.peers if p.robot]  # noqa: E731
    assert robots(shipped) == robots(by_hand)
    # --robots (bench fleet) replaces the names by a count; the fleet's list follows
    ten = load_deployment(ROOT / "deploy" / "fleet.toml", robots=10)
    assert ten.file.peers[-1].config["robots"] == [f"r{k}" for k in range(1, 11)]
    assert len([p for p in ten.file.peers if p.kind == "task"]) == 10


def test_names_with_hosts(tmp_path):
    path = write(tmp_path, '[hosts.a]\n[hosts.b]\n[[peers]]\nname = "user"\nkind = "fleet"\nhost = "a"\n'
                 '[robots]\nnames = ["x", "y", "z"]\nstarts = ["Home", "Lab", "Kitchen"]\nhosts = ["a", "b"]\n' + PEERS)  # fmt: skip
    d = load_deployment(path)
    hosts = {p.robot: p.host for p in d.file.peers if p.kind == "task"}
    assert hosts == {"x": "a", "y": "b", "z": "a"}
    assert {p.config["start"] for p in d.file.peers if p.robot == "z" and p.kind == "subtask"} == {"Kitchen"}


@pytest.mark.parametrize(
    ("template", "expected"),
    [
        ('names = ["a", "b", "a"]', [("duplicate_peer", "robots.names[2]")]),
        ('names = ["a"]\ncount = 2', [("invalid_field", "robots")]),
        ("starts = []", [("no_peers", "robots")]),
        ('count = 3\nstarts = ["Home", "Lobbby"]', [("unknown_location", "robots.starts[1]")]),
        ('names = ["f"]', [("invalid_field", "robots.names[0]")]),  # the file's own namespace
        ('count = 2\nprefix = "bad name"', [("invalid_field", "robots.prefix")]),
    ],
)
def test_a_bad_template_names_its_place(tmp_path, template, expected):
    path = write(tmp_path, FLEET + "[robots]\n" + template + "\n" + PEERS)
    assert [(code, where.removeprefix(f"{path}, ")) for code, where in faults(path)] == expected


def test_a_template_peer_is_checked_as_a_listed_one(tmp_path):
    bad = PEERS.replace('kind = "task"', 'kind = "task"\nconfig = { max_active_tasks = "many" }')
    (fault,) = faults(write(tmp_path, FLEET + "[robots]\ncount = 2\n" + bad))
    assert fault[0] == "invalid_field" and fault[1].endswith(
        "robot r1: robots.peers[2].config, max_active_tasks"
    ), fault
    named = PEERS.replace('name = "user"\nkind = "user"', 'name = "user"\nkind = "user"\nrobot = "r9"')
    (fault,) = faults(write(tmp_path, "[robots]\ncount = 2\n" + named))
    assert fault == ("invalid_field", f"{tmp_path / 'fleet.toml'}, robots.peers[3].robot")
    # a listed peer that clashes with a robot's
    clash = '[[peers]]\nrobot = "r2"\nname = "task"\nkind = "task"\n'
    (fault,) = faults(write(tmp_path, clash + "[robots]\ncount = 2\n" + PEERS))
    assert fault[0] == "duplicate_peer" and fault[1].endswith("robot r2: robots.peers[2]")
    # a robot on a host the file does not have
    hosts = '[hosts.a]\n[[peers]]\nname = "user"\nkind = "fleet"\nhost = "a"\n[robots]\ncount = 2\nhosts = ["a", "b"]\n'
    found = faults(write(tmp_path, hosts + PEERS))
    assert found[0][0] == "unknown_host" and found[0][1].endswith("robot r2: robots.peers[0].host"), found


def test_a_peer_that_names_the_files_own_robot_is_one_of_its_peers(tmp_path):
    """It was labelled <robot>/<name> while the launcher looked for <name>: never seen ready."""
    path = write(tmp_path, '[[peers]]\nrobot = "f"\nname = "user"\nkind = "fleet"\nconfig = { robots = ["r1"] }\n'
                 '[[peers]]\nrobot = "r1"\nname = "user"\nkind = "user"\n')  # fmt: skip
    fleet, robot = load_deployment(path).file.peers
    assert (fleet.robot, fleet.label) == (None, "user") and robot.label == "r1/user"
    d = load_deployment(path)
    assert peer_config(d, fleet, hub=1, speed=1, robot="renamed").robot == "renamed"  # follows --robot
    twice = write(
        tmp_path,
        '[[peers]]\nrobot = "f"\nname = "user"\nkind = "user"\n[[peers]]\nname = "user"\nkind = "user"\n',
    )
    assert faults(twice) == [("duplicate_peer", f"{twice}, peers[1]")]
