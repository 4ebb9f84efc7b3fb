"""New layers attached to a running deployment by key expression, without
restarting anything: the navigation layer under the subtask layer
(``opportune attach``) and the read-only observer (``opportune observe``)."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time

import msgspec
import pytest
import zenoh

from opportune.components.runtime.session import wait_alive
from opportune.components.runtime.signals import SAME_PRESS_S
from opportune.components.subtask.generalize import location_of
from opportune.schemas import topics
from opportune.schemas.codec import decode
from opportune.schemas.navigation import Pose
from opportune.schemas.requests import Accepted
from opportune.schemas.state import RobotState
from opportune.schemas.task import TaskRequest
from tests.conftest import ROOT, until
from tests.integration.layers import third_party_layers
from tests.integration.programs import Program

pytestmark = pytest.mark.slow  # every test here starts processes

NAVIGATION = ROOT / "deploy" / "navigation.toml"


def goto(room: str, owner: str = "Grace") -> TaskRequest:
    return TaskRequest(type="GoTo", owner=owner, latest_end_s=5000, params={"room": room})


def collect(session: zenoh.Session, key: str, kind: type, into: list) -> zenoh.Subscriber:
    lock = threading.Lock()

    def on_sample(sample: zenoh.Sample) -> None:
        with lock:
            into.append(decode(sample.payload.to_bytes(), kind))

    return session.declare_subscriber(key, on_sample)


def peer_output(layers, name: str) -> str:
    return "\n".join(next(p for p in layers.launch.peers if p.name == name).output)


def test_a_navigation_layer_attached_to_a_running_robot_moves_it(layers, tmp_path):
    launch = layers.launch
    pids = {p.name: p.process.pid for p in launch.peers}
    poses: list[Pose] = []
    states: list[RobotState] = []
    moves: list[dict] = []
    subs = [
        collect(launch.session, launch.keys.of(topics.NAV_POSE), Pose, poses),
        collect(launch.session, launch.keys.of(topics.STATE), RobotState, states),
        launch.session.declare_subscriber(
            f"{launch.keys.base}/data/moves", lambda s: moves.append(json.loads(s.payload.to_bytes()))
        ),
    ]
    file, env = third_party_layers(tmp_path)
    attach = Program.opportune("attach", file, "--robot", launch.robot, "--connect", launch.endpoint,
                               "--speed", str(launch.speed), env=env)  # fmt: skip
    try:
        assert wait_alive(launch.session, launch.keys.alive("navigation"), 30), attach.text
        layers.until(
            "the subtask layer to see it", lambda: "navigation layer up" in peer_output(layers, "subtask")
        )

        # 1. With the navigation layer attached, the robot goes to the Lab by its moves.
        reply = layers.submit(goto("Lab"))
        assert isinstance(reply, Accepted), reply
        layers.until("the GoTo done", lambda: getattr(layers.last(reply.task_id), "state", None) == "done")
        lab = [p for p in poses if p.goal == "Lab"]
        assert lab and lab[-1].status == "arrived" and lab[-1].from_location == "Lab", lab[-3:]
        assert any(0 < p.fraction < 1 for p in lab), "it moved in small steps along the edges"
        passed = [p.from_location for p in lab if p.fraction == 0.0]
        assert passed[0] == "Home" and passed[-1] == "Lab" and {"Corridor1", "Corridor2"} <= set(passed)
        # the task layer read the poses generalized to locations: every location
        # the robot's state named on the way is one a pose was generalized to
        on_the_way = {location_of(p) for p in lab}
        moving = [s.location for s in states if s.running is not None and s.t_s >= lab[0].t_s]
        assert moving and set(moving) <= on_the_way and moving[-1] == "Lab"
        assert "handed to the navigation layer" in peer_output(layers, "subtask")
        # the documented third-party layer, attached by its keys alone, counted the arrival
        layers.until("the move counted", lambda: bool(moves) and moves[-1]["arrivals"] == 1)

        # 2. Detached in the middle of a move, the simulation finishes it.
        reply = layers.submit(goto("Office103", owner="Erin"))
        assert isinstance(reply, Accepted), reply
        layers.until("a move to Office103 under way", lambda: any(p.goal == "Office103" for p in poses), 30)
        assert attach.stop(signal.SIGTERM, 20) == 0, attach.text
        assert "stopped 2 peers cleanly" in attach.text
        layers.until(
            "the second GoTo done", lambda: getattr(layers.last(reply.task_id), "state", None) == "done"
        )
        assert not any(p.goal == "Office103" and p.status == "arrived" for p in poses), (
            "it left before arriving"
        )
        assert "navigation layer gone" in peer_output(layers, "subtask")
        assert states[-1].location == "Office103"
        # nothing of the deployment was restarted
        assert {p.name: p.process.pid for p in launch.peers} == pids
        assert all(p.process.poll() is None for p in launch.peers)
    finally:
        attach.stop(signal.SIGTERM, 20)
        for s in subs:
            s.undeclare()


def test_ctrl_c_twice_kills_an_attached_layer_that_does_not_stop(layers):
    """attach's start is given the stop flag, so a second Ctrl-C hurries its stop as under ``up``."""
    launch = layers.launch
    attach = Program.opportune("attach", str(NAVIGATION), "--robot", launch.robot, "--connect", launch.endpoint,
                               "--speed", str(launch.speed))  # fmt: skip
    try:
        said = attach.wait_for(r"attached navigation \(pid (\d+)\)", timeout_s=60)
        navigation = int(said.group(1))
        os.kill(navigation, signal.SIGSTOP)  # it cannot see its SIGTERM
        attach.process.send_signal(signal.SIGINT)
        time.sleep(SAME_PRESS_S + 0.3)  # a second press, not the first passed on twice
        attach.process.send_signal(signal.SIGINT)
        assert attach.process.wait(timeout=20) == 1, attach.text  # a peer was killed: not a clean stop
        attach.reader.join(timeout=5)
        assert "asked to stop again: killing navigation without waiting" in attach.text, attach.text
        assert "did not stop within" not in attach.text, attach.text
        until("the navigation layer gone", lambda: not os.path.exists(f"/proc/{navigation}"), 10)
        # the deployment it was attached to goes on: nothing of it restarted or stopped
        assert all(p.process.poll() is None for p in launch.peers)
    finally:
        attach.stop(signal.SIGTERM, 20)


def test_the_observer_shows_a_running_deployment(layers):
    launch = layers.launch
    where = ["--robot", launch.robot, "--connect", launch.endpoint]
    observer = Program.opportune("observe", *where, "--interval", "0.1")
    try:
        layers.until(
            "a first frame", lambda: any(line.startswith("--- frame") for line in observer.lines), 30
        )
        reply = layers.submit(goto("Kitchen"))
        assert isinstance(reply, Accepted), reply
        task = reply.task_id
        layers.until("the GoTo done", lambda: getattr(layers.last(task), "state", None) == "done")

        def frames() -> list[str]:
            return [f for f in observer.text.split("--- frame ")[1:]]

        layers.until(
            "a frame with the task done", lambda: any(f"{task}" in f and " done " in f for f in frames())
        )
        layers.until(
            "a frame with the robot at the Kitchen", lambda: "state: at Kitchen, idle" in frames()[-1]
        )
    finally:
        code = observer.stop(signal.SIGINT)
    assert code == 0
    shown = frames()
    running = [f for f in shown if f"{task}" in f and " running " in f]
    assert running, "a frame showed the task running"
    assert any(f"{task}.visit" in f.split("schedule:")[1] for f in running), "and the subtask in the schedule"
    assert any("state: at Corridor1, running" in f for f in shown), "and the robot on its way"
    last = shown[-1]
    # no state file (--connect): the launcher told the building's day on srv/clock, so times of day
    assert re.match(rf"robot {launch.robot} at \d\d:\d\d \(mission [\d:]+\)", last.splitlines()[1]), last
    assert "peers: scheduler, subtask, task, user" in last
    # a late observer, once: it starts from a snapshot, so the idle robot's pool shows at once
    once = subprocess.run(
        [sys.executable, "-m", "opportune.components.cli", "observe", *where, "--once", "--wait", "2"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert once.returncode == 0, once.stderr
    assert "state: at Kitchen, idle" in once.stdout and "pool: 1 task, 1 subtask executed" in once.stdout
    # ... and without the snapshot, only what is published: the pool waits for its next change
    passive = subprocess.run(
        [sys.executable, "-m", "opportune.components.cli", "observe", *where, "--once", "--wait", "2",
         "--no-snapshot"], capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert passive.returncode == 0, passive.stderr
    assert "state: at Kitchen, idle" in passive.stdout and "pool: none heard yet" in passive.stdout


def test_under_mutual_tls_and_access_control_each_new_layer_has_its_role(tmp_path):
    """The secure profile: the navigation layer may take goals and publish poses,
    the observer may read the state; a client identity may not read it.  The task
    layer republishes its pool, so an observer that comes later sees it at once."""
    from opportune.components.launcher.client import Client
    from opportune.components.launcher.deployment import load_deployment
    from opportune.components.launcher.launch import Launch
    from opportune.components.security.certs import make_credentials

    credentials = tmp_path / "credentials"
    make_credentials(credentials)
    secure = (
        f'record = false\nzenoh = "secure"\nclient_zenoh = "secure-client"\ncredentials = "{credentials}"'
    )
    path = tmp_path / "secure.toml"
    text = (ROOT / "tests" / "fixtures" / "layers.toml").read_text().replace("record = false", secure)
    # the pool and the schedule again every half second, for observers that come later
    text = text.replace("config = { options = {", "config = { republish_s = 0.5, options = {")
    assert "republish_s" in text
    path.write_text(text)
    nav = tmp_path / "navigation.toml"
    nav.write_text(NAVIGATION.read_text().replace("record = false", secure))
    launch = Launch(load_deployment(path), robot="it-secure-nav", port=0, echo=None)
    attach = None
    try:
        launch.start()
        assert launch.session is not None and launch.clock is not None  # started
        poses: list[Pose] = []
        sub = collect(launch.session, launch.keys.of(topics.NAV_POSE), Pose, poses)
        where = ["--robot", launch.robot, "--connect", launch.endpoint]
        attach = Program.opportune("attach", str(nav), *where, "--speed", str(launch.speed))
        assert wait_alive(launch.session, launch.keys.alive("navigation"), 30), attach.text
        with Client(
            launch.robot, [launch.endpoint], 10, profile="secure-client", credentials=str(credentials)
        ) as c:
            now = launch.clock.now_s()
            request = msgspec.structs.replace(goto("Lab"), earliest_start_s=now, latest_end_s=now + 5000)
            assert isinstance(c.submit(request), Accepted)
        until("an arrival at the Lab", lambda: any(p.status == "arrived" and p.goal == "Lab" for p in poses), 30,
              failed=launch.check, seen=lambda: poses[-3:])  # fmt: skip
        subtask = "\n".join(next(p for p in launch.peers if p.name == "subtask").output)
        assert "handed to the navigation layer" in subtask

        def observe(identity: str, *more: str) -> subprocess.CompletedProcess[str]:
            cmd = [sys.executable, "-m", "opportune.components.cli", "observe", *where, "--once", "--wait", "3",
                   "--zenoh", "secure-client", "--credentials", str(credentials), "--identity", identity,
                   *more]  # fmt: skip
            return subprocess.run(cmd, capture_output=True, text=True, timeout=60)

        user = next(p for p in launch.peers if p.name == "user")
        until("the GoTo to end", lambda: any("status t1-GoTo: done" in line for line in user.output), 30,
              failed=launch.check)  # the pool's last change
        seen = observe("observer")  # later than that: it hears the pool and the schedule republished
        assert seen.returncode == 0 and "state: at Lab" in seen.stdout, seen.stdout + seen.stderr
        assert "pool: 1 task, 1 subtask executed" in seen.stdout and "t1-GoTo " in seen.stdout, seen.stdout
        assert "schedule: 0 subtasks" in seen.stdout
        refused = observe("client", "--no-snapshot")  # subscribing, it sees the tokens, never the state
        assert "state: none heard yet" in refused.stdout, refused.stdout + refused.stderr
        sub.undeclare()
    finally:
        if attach is not None:
            attach.stop(signal.SIGTERM, 20)
        codes = launch.close()
        for peer in launch.peers:
            print(f"----- {peer.name} (exit {codes.get(peer.name)}) -----\n" + "\n".join(peer.output))
