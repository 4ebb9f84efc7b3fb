"""One deployment over three hosts, through a Zenoh router, with a cut link.

Each host is a network namespace of this machine with its own address
(tests/integration/netns.py): the router runs in one, and each host's
launcher (``opportune up deploy/multihost.toml --host NAME``) in its own, as
a user runs them on separate machines.  The demo scenario plays to the end
while the robot's link is cut and restored in the middle.  Then every
accepted task has ended done, or cancelled with a reason; the robot's trace
passes the validator; no launcher restarted or stopped a peer because of the
cut; and the robot is heard again soon after its link is back.

That test is skipped, with the reason, where network namespaces cannot be
made (not root, no iproute2); the mission clock's hand-over between two
hosts' launchers is also checked on loopback, which needs no privilege."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time

import pytest

from opportune.components.launcher.deployment import load_deployment
from opportune.components.launcher.launch import Launch, LaunchError, free_port
from opportune.components.replay.reading import read_recording
from opportune.components.runtime.session import open_session
from opportune.components.world.scenario import find_scenario
from opportune.schemas import topics
from opportune.schemas.codec import decode
from opportune.schemas.commands import StartSubtask, SubtaskCommand
from opportune.schemas.decisions import Decision
from opportune.schemas.events import Event
from opportune.schemas.pool import Snapshot
from opportune.schemas.state import RobotState
from opportune.schemas.status import TaskStatus
from tests.conftest import ROOT, until
from tests.integration.missions import Run, assert_valid_trace
from tests.integration.netns import ROUTER_ADDRESS, network, why_not
from tests.integration.programs import OPPORTUNE, Program, exited_of

pytestmark = pytest.mark.slow  # every test here starts processes

REASON = why_not()

DEPLOYMENT = ROOT / "deploy" / "multihost.toml"
ROBOT, PORT = "demo", 7460  # the file's namespace and each host's loopback port
SPEED = 120  # the file's: a mission hour in 30 s
CUT_S = 5.0  # how long the robot's link stays down: more than the 2 s lease, so the cut is noticed
TERMINAL = {"done", "cancelled", "rejected"}
# The demo's tasks whose windows (to 50 and 60 mission minutes) leave room to
# do a subtask again after a cut; the scenario's world changes are all over by then.
ROOMY = ("t5-Escort", "t3-Transport")


class Observed:
    """What the observer on the base host printed, decoded."""

    def __init__(self, observer: Program) -> None:
        self.observer = observer

    def samples(self, kind: str) -> list[tuple[float, bytes]]:
        out = []
        for line in list(self.observer.lines):
            if line.startswith(f'{{"kind": "{kind}"'):
                record = json.loads(line)
                out.append((record["wall"], json.dumps(record["payload"]).encode()))
        return out

    def states(self) -> list[tuple[float, RobotState]]:
        return [(wall, decode(raw, RobotState)) for wall, raw in self.samples("state")]

    def last_statuses(self) -> dict[str, str]:
        return {s.task_id: s.state for s in (decode(raw, TaskStatus) for _, raw in self.samples("status"))}

    def run(self) -> Run:
        run = Run()
        run.statuses = [decode(raw, TaskStatus) for _, raw in self.samples("status")]
        run.decisions = [decode(raw, Decision) for _, raw in self.samples("decisions")]
        run.events = [decode(raw, Event) for _, raw in self.samples("events")]
        run.states = [state for _, state in self.states()]
        run.commands = [decode(raw, SubtaskCommand) for _, raw in self.samples("command")]
        snapshots = self.samples("snapshot")
        run.snapshot = decode(snapshots[-1][1], Snapshot) if snapshots else None
        return run


@pytest.mark.skipif(REASON is not None, reason=f"network namespaces: {REASON}")
def test_a_scenario_runs_across_three_hosts_while_the_robots_link_is_cut(tmp_path):
    scenario = find_scenario("demo")
    programs: list[Program] = []

    def start(name: str, host: str, argv: list[str], stdin: bool = False) -> Program:
        program = Program(name, [*net.run_in(host), *argv], cwd=tmp_path, env={"PYTHONPATH": str(ROOT)}, stdin=stdin)
        programs.append(program)
        return program

    with network(["base", "robot", "world"]) as net:
        try:
            router = start(
                "router", "router", [*OPPORTUNE, "router", "--listen", f"tcp/{ROUTER_ADDRESS}:7447"]
            )
            router.wait_for("listening on")
            up = [*OPPORTUNE, "up", str(DEPLOYMENT), "--speed", str(SPEED), "--host"]
            base = start("base", "base", [*up, "base"])
            observer = start("observer", "base", [sys.executable, "-m", "tests.integration.observe", ROBOT,
                                                  f"tcp/127.0.0.1:{PORT}"], stdin=True)  # fmt: skip
            observer.wait_for('"kind": "ready"')
            robot = start("robot", "robot", [*up, "robot"])
            world = start("world", "world", [*up, "world"])
            launchers = [base, robot, world]
            for launcher in launchers:
                launcher.wait_for(r"deployment \S+ \(host \w+, connected to .*\) up:", timeout_s=120)
            seen = Observed(observer)

            # Cut the robot off while it runs a subtask of a task whose window has
            # room for it to be done again: the cut must cost no task that fits.
            def under_way() -> str | None:
                states = seen.states()
                running = states[-1][1].running if states else None
                roomy = running is not None and running.subtask_id.split(".")[0] in ROOMY
                return running.subtask_id if roomy else None  # type: ignore[union-attr]

            cut_during = until("the robot under way with a roomy task", under_way, 90, failed=exited_of(programs))
            router_mark = len(router.lines)
            cut_at = time.time()
            net.cut("robot")
            print(f"multihost: the robot's link cut at mission time {seen.states()[-1][1].t_s} s, "
                  f"while it ran {cut_during}")  # fmt: skip
            down = router.wait_for(r"^(\d+\.\d+) opportune/demo/alive/subtask down", 30, since=router_mark)
            noticed_s = float(down.group(1)) - cut_at
            until("the cut to last", lambda: time.time() - cut_at >= CUT_S, CUT_S + 5, failed=exited_of(programs))
            router_mark = len(router.lines)
            restored_at = time.time()
            net.restore("robot")
            back = router.wait_for(r"^(\d+\.\d+) opportune/demo/alive/subtask up", 30, since=router_mark)
            router_back_s = float(back.group(1)) - restored_at
            heard = until(
                "a robot state at the base after the link is back",
                lambda: next((wall for wall, _ in seen.states() if wall > restored_at), None),
                30,
                failed=exited_of(programs),
            )
            state_back_s = float(heard) - restored_at  # type: ignore[arg-type]
            print(f"multihost: the router noticed the cut {noticed_s:.2f} s after it; once the link was "
                  f"back, the robot's token reached the router after {router_back_s:.2f} s and its state "
                  f"the base after {state_back_s:.2f} s")  # fmt: skip

            def over() -> bool:
                last = seen.last_statuses()
                return len(last) >= scenario.requests and all(s in TERMINAL for s in last.values())

            until("every task of the scenario to end", over, 120, failed=exited_of(programs))
            observer.send("snapshot")
            observer.wait_for('"kind": "snapshot"', 30)
            run = seen.run()
        finally:
            codes = {p.name: p.stop(signal.SIGTERM, 20, shown=400) for p in reversed(programs)}

    # Nothing restarted or stopped because of the cut, and every launcher stopped cleanly.
    for launcher in launchers:
        assert codes[launcher.name] == 0, f"{launcher.name} exited {codes[launcher.name]}"
        # the launcher's own lines (its peers' are prefixed "name | ")
        assert launcher.find(r"^(peer \S+ .*(restart \d+ of|is gone)|error:)") is None, launcher.name
    assert run.snapshot is not None and isinstance(run.snapshot, Snapshot)
    for pooled in run.snapshot.pool.tasks:
        assert pooled.state in ("done", "cancelled"), (pooled.task.id, pooled.state)
        if pooled.state == "cancelled":
            assert pooled.reason, f"{pooled.task.id} cancelled without a reason"
    outcome = {p.task.id: p.state for p in run.snapshot.pool.tasks}
    accepted = {s.task_id for s in run.statuses if s.state == "accepted"}
    assert accepted <= set(outcome), f"accepted tasks missing from the pool: {accepted - set(outcome)}"
    cut_task = str(cut_during).split(".")[0]
    assert outcome[cut_task] == "done", (
        f"{cut_task}, running when the link was cut, ended {outcome[cut_task]}"
    )
    starts = [c for c in run.commands if isinstance(c, StartSubtask)]
    assert starts and any(s.location != "Home" for s in run.states), "the robot never moved"
    # The recorder on the base recorded the robot's states from its host, up to
    # the cut and again after it, and none while the link was down.
    (path,) = (tmp_path / "recordings").glob("*.mcap")
    states = [m.log_time_ns / 1e9 for m in read_recording(path).on("data/state")]
    assert any(t < cut_at for t in states) and any(t > restored_at for t in states)
    assert not [t for t in states if cut_at + 0.5 < t < restored_at], "states crossed a cut link"
    print("multihost outcome:", {p.task.id: (p.state, p.reason) for p in run.snapshot.pool.tasks})
    print("multihost decisions:", [(d.action, d.task_id, d.reason) for d in run.decisions])
    print("multihost events:", [(type(e).__name__, e.parameter, e.detail) for e in run.events])
    assert_valid_trace(run)


TWO_HOSTS = """
robot = "it-clock"
record = false
[hosts.base]
connect = ["tcp/127.0.0.1:{router}"]
clock = true
[hosts.robot]
connect = ["tcp/127.0.0.1:{router}"]
[[peers]]
name = "scheduler"
kind = "scheduler"
host = "base"
[[peers]]
name = "subtask"
kind = "subtask"
host = "robot"
config = {{ start = "Home", state_period_s = 0.2 }}
"""


def test_the_clocks_owner_hands_its_epoch_to_the_other_host(tmp_path):
    """Two hosts' launchers on loopback through a router: the base waits for the
    robot's peer, starts the clock, and the robot's launcher takes the same
    epoch; a robot started at another speed is refused, saying so; the base
    started again mid-mission goes on with the running clock."""
    router_port = free_port()
    path = tmp_path / "two.toml"
    path.write_text(TWO_HOSTS.format(router=router_port))
    deployment = load_deployment(path)
    router = open_session("router", listen=[f"tcp/127.0.0.1:{router_port}"])
    base = Launch(deployment, host="base", port=0, echo=None, speed=100)
    robot = Launch(deployment, host="robot", port=0, echo=None, speed=100)
    launches = [base, robot]  # each made just before it starts: its free port is picked when made
    try:
        starting = threading.Thread(target=robot.start)  # both wait on each other: one in a thread
        starting.start()
        base.start()
        starting.join(timeout=60)
        assert base.clock is not None and robot.clock is not None
        # one wall clock here: the robot's estimate of the base's clock offset is the round trip's noise
        assert abs(robot.clock_offset_s) < 0.5
        assert robot.clock.epoch == base.clock.epoch - robot.clock_offset_s
        assert robot.clock.speed == base.clock.speed == 100
        assert [p.name for p in base.peers] == ["scheduler"] and [p.name for p in robot.peers] == ["subtask"]

        def robot_state_on_the_base_clock():  # the robot's state, published on the robot's host
            assert base.session is not None and base.clock is not None
            with base.session.declare_subscriber(base.keys.of(topics.STATE)) as states:
                sample = states.recv()
            return decode(sample.payload.to_bytes(), RobotState).t_s, base.clock.now_s()

        t_robot, t_base = robot_state_on_the_base_clock()
        assert abs(t_robot - t_base) <= 100 * 2, (t_robot, t_base)  # one clock: within two real seconds
        slow = Launch(deployment, host="robot", port=0, echo=None, speed=50, ready_timeout_s=30)
        launches.append(slow)
        with pytest.raises(LaunchError, match=r"x50.*x100: start every host with the same --speed"):
            slow.start()
        assert base.check() is None and robot.check() is None  # a refused launcher disturbs nobody

        # The base's launcher stops and starts again mid-mission: the robot's
        # launcher minds only its own peers, and the new base takes the running
        # clock from the robot's instead of starting a new mission.
        epoch = base.clock.epoch
        base.close()
        assert robot.check() is None
        again = Launch(deployment, host="base", port=0, echo=None, speed=100)
        launches.append(again)
        again.start()
        assert again.clock is not None and abs(again.clock.epoch - epoch) < 0.5
        assert again.clock.epoch == robot.clock.epoch - again.clock_offset_s
        assert again.check() is None and robot.check() is None
    finally:
        for launch in reversed(launches):
            launch.close()
        router.close()


def test_a_host_waiting_for_the_others_stops_on_a_signal(tmp_path):
    """Waiting for the clock's owner can last: Ctrl-C ends it at once (not at
    the file's 600 s), and the host's peers stop with the launcher."""
    path = tmp_path / "alone.toml"
    path.write_text(
        TWO_HOSTS.format(router=free_port()).replace(
            "record = false", "record = false\nready_timeout_s = 600"
        )
    )
    up = Program("robot", [*OPPORTUNE, "up", str(path), "--host", "robot", "--port", "0"], cwd=tmp_path,
                 env={"PYTHONPATH": str(ROOT)})
    try:
        up.wait_for(r"subtask \| .*ready as", 60)
        up.process.send_signal(signal.SIGINT)
        code = up.process.wait(timeout=60)
    finally:
        up.stop(signal.SIGTERM, 20)
    assert code == 1 and up.find("stopped by a signal before the mission clock started"), code
    assert up.find(r"subtask \| .*got SIGTERM, stopping"), "the host's peer was not stopped"


def test_a_router_that_cannot_listen_says_so():
    port = free_port()
    with open_session("router", listen=[f"tcp/127.0.0.1:{port}"]):  # the port is taken
        done = subprocess.run([*OPPORTUNE, "router", "--listen", f"tcp/127.0.0.1:{port}"],
                              capture_output=True, text=True, timeout=60)  # fmt: skip
    assert done.returncode == 1, done
    assert (
        f"error: the router cannot listen on tcp/127.0.0.1:{port}" in done.stderr
        and "Traceback" not in done.stderr
    )
