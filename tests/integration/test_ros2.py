"""A ROS 2 robot under Opportune, for real: the bridge and the simulated ROS 2 robot are
rclpy nodes in processes of their own that meet over Fast DDS on this host only
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, a ``ROS_DOMAIN_ID`` of each test's own),
under a deployment of real Zenoh peers.  Skipped, saying so, without the ros2 extra."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from opportune.components.demo.run import recording_to
from opportune.components.launcher.client import Client
from opportune.components.launcher.launch import Launch
from opportune.components.ros2.config import ros2_missing
from opportune.components.runtime.collect import Collector
from opportune.schemas import topics
from opportune.schemas.decisions import Decision
from opportune.schemas.requests import Accepted
from opportune.schemas.ros2 import Ros2Call, Ros2Cancel, Ros2CancelReply, Ros2Goal, Ros2GoalStatus
from opportune.schemas.state import RobotState
from opportune.schemas.status import TaskStatus
from opportune.schemas.task import TaskRequest
from tests.conftest import ROOT, close_and_show, until

from .ros2_support import beyond_loopback, dds_environment, quick_visits, ros_domain, sim_deployment

pytestmark = [
    pytest.mark.ros2,
    pytest.mark.slow,
    pytest.mark.skipif(ros2_missing() is not None, reason=f"needs the ros2 extra: {ros2_missing()}"),
]
WATCHED = (topics.STATUS, topics.STATE, topics.DECISIONS, topics.ROS2_SENT, topics.ROS2_HEARD, topics.NAV_POSE)


@pytest.fixture
def domain(monkeypatch: pytest.MonkeyPatch) -> Iterator[int]:
    """A DDS domain of this test's own, on this host only, in this process and every one it starts."""
    with ros_domain() as domain_id:
        monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
        monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        yield domain_id


class Robot:
    """A running ros2-sim deployment, its client and what it said."""

    def __init__(self, launch: Launch, heard: Collector) -> None:
        self.launch, self.heard = launch, heard
        self.client = Client(launch.robot, [launch.endpoint])
        self.killed: set[str] = set()  # peers a test killed: their exit is no failure of the test

    def failure(self) -> str | None:
        reason = self.launch.check()
        if reason and any(reason.startswith(f"peer {name} ") for name in self.killed):
            return None
        return reason

    def kill(self, name: str) -> None:
        peer = self.peer(name)
        self.killed.add(name)
        os.killpg(peer.process.pid, signal.SIGKILL)
        peer.process.wait()

    def submit(self, room: str, latest_end_s: int = 3000, priority: int = 5, **params: str) -> str:
        now = self.launch.clock.now_s() if self.launch.clock else 0
        kind = params.pop("type", "GoTo")
        request = TaskRequest(type=kind, owner="Grace", earliest_start_s=now, latest_end_s=now + latest_end_s,
                              priority=priority, params=params or {"room": room})  # fmt: skip
        reply = self.client.submit(request)
        assert isinstance(reply, Accepted), reply
        return reply.task_id

    def status(self, task_id: str) -> TaskStatus | None:
        seen = [s for s in self.heard.messages(topics.STATUS) if s.task_id == task_id]
        return seen[-1] if seen else None

    def until(self, what: str, condition, timeout_s: float = 90.0):  # noqa: ANN001, ANN201
        return until(what, condition, timeout_s, every_s=0.05, failed=self.failure,
                     seen=lambda: f"statuses: {self.heard.messages(topics.STATUS)[-4:]}")  # fmt: skip

    def ended(self, task_id: str, timeout_s: float = 90.0) -> TaskStatus:
        return self.until(f"{task_id} over", lambda: (s := self.status(task_id)) and s.state in ("done", "cancelled") and s,
                          timeout_s)  # fmt: skip

    def sent(self, kind: type) -> list:
        return [m for m in self.heard.messages(topics.ROS2_SENT) if isinstance(m, kind)]

    def heard_of(self, kind: type) -> list:
        return [m for m in self.heard.messages(topics.ROS2_HEARD) if isinstance(m, kind)]

    def peer(self, name: str):  # noqa: ANN201
        return next(p for p in self.launch.peers if p.name == name)


@pytest.fixture
def ros2(domain: int, request: pytest.FixtureRequest, tmp_path) -> Iterator:  # noqa: ANN001
    """Start the ros2-sim deployment with a test's settings: ``ros2(rosbot={...}, navigation={...})``."""
    started: list[Launch] = []

    def start(**configs: dict) -> Robot:
        name = re.sub(r"[^A-Za-z0-9_-]", "-", request.node.name)[:40]
        deployment = recording_to(sim_deployment(**configs), str(tmp_path / "run.mcap"))
        launch = Launch(deployment, robot=name, port=0, echo=None)
        started.append(launch)
        launch.start()
        assert launch.session is not None
        heard = Collector(launch.session, launch.keys, WATCHED, keep=True)
        robot = Robot(launch, heard)
        robots.append(robot)
        robot.client.__enter__()
        return robot

    robots: list[Robot] = []
    yield start
    for robot in robots:
        robot.client.__exit__(None, None, None)
        robot.heard.close()
    for launch in started:
        close_and_show(launch)


def test_a_goal_nav2_aborts_fails_the_subtask_with_nav2s_outcome_and_the_repair_runs(ros2):
    robot = ros2(rosbot={"abort_at": ["Kitchen"], "abort_after_s": 5.0})
    kitchen = robot.submit("Kitchen", priority=8)
    office = robot.submit("Office101", priority=2)
    cancelled = robot.ended(kitchen)
    assert cancelled.state == "cancelled"
    assert "Nav2 aborted the goal to Kitchen" in cancelled.reason and "ABORTED" in cancelled.reason, cancelled
    # the failure went up as the subtask's, and the task layer repaired around it; waited for, not
    # read at once: the state comes from the subtask layer and the status from the user layer, on
    # links of their own, so the status can reach this test first (it did, once, in a loaded CI run)
    def failed() -> bool:
        finished = [s.finished for s in robot.heard.messages(topics.STATE) if s.finished is not None]
        return any(f.outcome == "failed" and "Nav2 aborted" in f.detail for f in finished)

    until("the subtask's failure, with Nav2's outcome, in the robot's state", failed, 10.0)

    def decided() -> bool:
        decisions: list[Decision] = robot.heard.messages(topics.DECISIONS)
        return any(d.task_id == kitchen and d.action == "cancel" and "Nav2 aborted" in d.reason for d in decisions)

    until("the task layer's decision to cancel the task, with Nav2's outcome", decided, 10.0)
    assert robot.ended(office).state == "done"  # the rest of the plan goes on
    aborted = [h for h in robot.heard_of(Ros2GoalStatus) if h.status == "ABORTED" and h.send is not None]
    assert aborted, "Nav2's ABORTED was heard, on the recording's channel"


def test_a_lost_localization_fails_the_subtask_and_stops_the_robot(ros2):
    # lost 20 s of ROS time into its first goal (an edge of 300 s at 0.1 m/s), noticed 0.5 s of wall time later
    robot = ros2(rosbot={"lose_pose_at_goal": 1, "lose_after_s": 20.0, "speed_mps": 0.1}, navigation={"lost_after_s": 0.5})
    task = robot.submit("Lab")
    cancelled = robot.ended(task)
    assert cancelled.state == "cancelled" and "the robot is lost" in cancelled.reason, cancelled
    assert "no pose from the robot" in cancelled.reason
    # the robot's Nav2 goal was cancelled, and the robot said it was
    (cancel,) = robot.sent(Ros2Cancel)
    robot.until("the cancel's reply", lambda: any(r.uuid == cancel.uuid for r in robot.heard_of(Ros2CancelReply)))
    reply = next(r for r in robot.heard_of(Ros2CancelReply) if r.uuid == cancel.uuid)
    assert reply.meaning == "ERROR_NONE" and cancel.uuid in reply.canceling


def test_amcl_silent_while_the_robot_drives_on_is_a_lost_localization(ros2):
    # 20 s of ROS time into its first goal AMCL stops; odometry goes on, showing the robot driving
    robot = ros2(rosbot={"lose_pose_at_goal": 1, "lose_after_s": 20.0, "speed_mps": 0.1, "odom_when_lost": True},
                 navigation={"lost_after_s": 2.0})  # fmt: skip
    task = robot.submit("Lab")
    cancelled = robot.ended(task)
    assert cancelled.state == "cancelled" and "the robot's localization is lost" in cancelled.reason, cancelled
    assert "AMCL published no pose" in cancelled.reason and "odometry says the robot moved" in cancelled.reason
    (cancel,) = robot.sent(Ros2Cancel)  # and the robot was stopped
    assert cancel.why == "the robot is lost"


def test_a_cancelled_task_reaches_the_robot_as_cancel_goal(ros2):
    robot = ros2()
    task = robot.submit("Lab")
    robot.until("the robot under way", lambda: any(isinstance(m, Ros2Goal) and m.send >= 2 for m in
                                                   robot.heard.messages(topics.ROS2_SENT)))  # fmt: skip
    robot.client.cancel(task, "changed my mind")
    assert robot.ended(task).state == "cancelled"
    robot.until("cancel_goal sent", lambda: robot.sent(Ros2Cancel))
    (cancel,) = robot.sent(Ros2Cancel)
    # at once, or when Nav2 showed the goal if the stop came before (on /goal_pose its UUID is Nav2's)
    assert cancel.why in ("stopped by the layer above", "stopped by the layer above, before Nav2 showed the goal")
    robot.until("Nav2's CANCELED", lambda: any(h.uuid == cancel.uuid and h.status == "CANCELED"
                                               for h in robot.heard_of(Ros2GoalStatus)))  # fmt: skip
    robot.until("the cancel's reply", lambda: any(r.uuid == cancel.uuid for r in robot.heard_of(Ros2CancelReply)))
    reply = next(r for r in robot.heard_of(Ros2CancelReply) if r.uuid == cancel.uuid)
    assert reply.meaning == "ERROR_NONE" and reply.canceling == [cancel.uuid]
    assert "cancel_goal " + cancel.uuid[:8] in "\n".join(robot.peer("rosbot").output)  # the robot's own log


def test_the_robot_killed_mid_move_reports_no_move_done(ros2):
    robot = ros2(navigation={"lost_after_s": 2.0})
    task = robot.submit("Lab")
    robot.until("the robot on its second edge", lambda: any(isinstance(m, Ros2Goal) and m.send >= 2 for m in
                                                            robot.heard.messages(topics.ROS2_SENT)))  # fmt: skip
    robot.kill("rosbot")
    cancelled = robot.ended(task)
    assert cancelled.state == "cancelled", cancelled
    assert "Nav2 went away" in cancelled.reason or "the robot is lost" in cancelled.reason, cancelled
    states: list[RobotState] = robot.heard.messages(topics.STATE)
    assert not any(s.finished and s.finished.outcome == "done" for s in states), "no move was reported done"
    assert states[-1].location != "Lab"


def test_the_bridge_killed_mid_move_fails_the_subtask_instead_of_simulating_it(ros2):
    robot = ros2()
    task = robot.submit("Lab")
    robot.until("the robot under way", lambda: robot.sent(Ros2Goal))
    robot.kill("navigation")
    cancelled = robot.ended(task)
    assert cancelled.state == "cancelled" and "the navigation layer went away" in cancelled.reason, cancelled
    assert "takeover = false" in cancelled.reason
    states: list[RobotState] = robot.heard.messages(topics.STATE)
    assert not any(s.finished and s.finished.outcome == "done" for s in states)
    # nor does a later move get simulated: it fails at once, saying why
    later = robot.submit("Kitchen")
    assert "no navigation layer is up" in robot.ended(later).reason


def test_operations_go_to_the_robots_trigger_services_and_their_failure_fails_the_subtask(ros2):
    robot = ros2(
        subtask={"operations_below": ["PickUp", "DropOff"]},
        navigation={"operations": {"PickUp": "/test_ops/pick_up", "DropOff": "/test_ops/drop_off"}},
        rosbot={"operations": {"/test_ops/pick_up": {"duration_s": 30.0, "message": "picked"},
                               "/test_ops/drop_off": {"succeed": False, "message": "gripper jammed"}}},
    )  # fmt: skip
    task = robot.submit("", type="Transport", object="Mail", **{"from": "MailRoom", "to": "Kitchen"})
    cancelled = robot.ended(task)
    assert cancelled.state == "cancelled" and "DropOff failed" in cancelled.reason
    assert "/test_ops/drop_off said: gripper jammed" in cancelled.reason, cancelled
    finished = {s.finished.subtask_id: s.finished.outcome for s in robot.heard.messages(topics.STATE) if s.finished}
    assert finished == {f"{task}.pick": "done", f"{task}.drop": "failed"}, finished
    calls = [m.to for m in robot.sent(Ros2Call)]
    assert calls == ["/test_ops/pick_up", "/test_ops/drop_off"]


def test_the_processes_join_no_multicast_group_beyond_loopback(domain, tmp_path):
    """The deployment runs in a network namespace of its own, with an interface besides
    loopback (a veth pair whose both ends are in it: nothing leaves the namespace): its ROS 2 processes join no group there.  The same check on a node
    started without LOCALHOST finds Fast DDS's discovery group (so it can fail)."""
    from tests.integration.netns import why_not

    reason = why_not()
    if reason:
        pytest.skip(f"the multicast check runs the processes in a network namespace: {reason}")
    tag = f"oros{os.getpid() % 10000}"
    made: list[str] = []

    def namespace(name: str) -> str:
        ns = f"{tag}-{name}"
        for cmd in (["netns", "add", ns], ["-n", ns, "link", "set", "lo", "up"],
                    ["-n", ns, "link", "add", "eth0", "type", "veth", "peer", "name", "eth1"],
                    ["-n", ns, "link", "set", "eth1", "up"],
                    ["-n", ns, "link", "set", "eth0", "multicast", "on", "up"],
                    ["-n", ns, "addr", "add", "198.18.0.2/24", "dev", "eth0"]):  # fmt: skip
            subprocess.run(["ip", *cmd], check=True, capture_output=True, timeout=20)
            if cmd[0] == "netns":
                made.append(ns)
        return ns

    env = {**dds_environment(domain), "OPPORTUNE_DATA_DIR": str(tmp_path)}
    up = control = None
    try:
        ns = namespace("up")
        up = subprocess.Popen(["ip", "netns", "exec", ns, sys.executable, "-m", "opportune.components.cli", "up",
                               str(ROOT / "tests" / "fixtures" / "ros2-sim.toml"), "--robot", "igmp"],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)  # fmt: skip
        lines: list[str] = []
        assert up.stdout is not None
        for line in up.stdout:
            lines.append(line)
            if "Ctrl-C stops it" in line or line.startswith("error"):
                break
        assert "Ctrl-C stops it" in lines[-1], "".join(lines)
        peers = [int(m.group(1)) for m in re.finditer(r"^started \S+ \(\w+, pid (\d+)\)", "".join(lines), re.M)]
        assert len(peers) >= 6
        for pid in peers:  # every peer runs in the namespace, the ROS ones among them
            assert os.readlink(f"/proc/{pid}/ns/net") == os.readlink(f"/proc/{up.pid}/ns/net")
        assert beyond_loopback(up.pid) == [], "a ROS 2 process joined a multicast group beyond loopback"
        # the check can fail: a node without LOCALHOST joins DDS's discovery group on eth0
        other = namespace("control")
        probe = ("import rclpy, time; rclpy.init(); n = rclpy.create_node('probe'); print('up', flush=True); "
                 "time.sleep(60)")  # fmt: skip
        control = subprocess.Popen(["ip", "netns", "exec", other, sys.executable, "-c", probe], stdout=subprocess.PIPE,
                                   text=True, env={**env, "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"})  # fmt: skip
        assert control.stdout is not None and control.stdout.readline().strip() == "up"
        assert ("eth0", "239.255.0.1") in beyond_loopback(control.pid)
    finally:
        for process in (control, up):
            if process is not None and process.poll() is None:
                process.send_signal(signal.SIGINT if process is up else signal.SIGKILL)
                try:
                    process.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    process.kill()
        for ns in made:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=20)


def test_the_demo_morning_on_the_ros2_robot_ends_as_on_the_built_in_simulation(domain, tmp_path):
    """`opportune demo --deployment ros2` (the simulated ROS 2 robot, the bridge's /clock) and
    `opportune demo` (the built-in simulation): every task done, cancelled or rejected alike."""
    env = {**os.environ, "OPPORTUNE_DATA_DIR": str(tmp_path)}
    runs: dict[str, dict[str, str]] = {}
    summaries: dict[str, str] = {}
    robots: dict[str, str] = {}
    recordings: dict[str, Path] = {}

    def demo(name: str, extra: list[str], tag: str = "") -> None:
        robots[name], recordings[name] = f"demo-{name}{tag}-{domain}", tmp_path / f"{name}{tag}.mcap"
        done = subprocess.run([sys.executable, "-m", "opportune.components.cli", "demo", *extra, "--robot",
                               robots[name], "--recording", str(recordings[name])],
                              capture_output=True, text=True, timeout=600, env=env)  # fmt: skip
        assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
        summaries[name] = done.stdout.split("\nsummary:\n", 1)[1]
        runs[name] = dict(re.findall(r"^  (t\d+-\w+)\s+(\w+)\s+at", summaries[name], re.M))

    demo("ros2", ["--deployment", "ros2"])
    demo("sim", [])
    if runs["ros2"] != runs["sim"]:
        # At 60x a second of wall time is a minute of the mission: a ROS 2 robot that stalls for a
        # second drives a minute late, and the morning sheds a task the plan no longer holds.  The
        # simulated robot's multi-threaded executor did that (most of a core; CI failed on it twice
        # in a row); on a single thread it has not been seen, but a busy machine can still stall a
        # process, so a differing run is run once more, and must match then.  What is checked is
        # that the ROS 2 robot does the morning as the simulation does.
        first = summaries["ros2"]
        demo("ros2", ["--deployment", "ros2"], tag="-again")
        assert runs["ros2"] == runs["sim"], (runs, "first ROS 2 run:\n" + first, "again:\n" + summaries["ros2"])
    assert runs["ros2"] == runs["sim"] and len(runs["sim"]) >= 6, runs
    assert {"done", "cancelled", "rejected"} <= set(runs["sim"].values())
    # the recording holds what the ROS 2 robot did, on channels of their own, with schemas
    from mcap.reader import make_reader

    with open(recordings["ros2"], "rb") as f:
        counts: dict[str, int] = {}
        schemas: dict[str, str] = {}
        ros_times: list[tuple[float, float]] = []
        for schema, channel, message in make_reader(f).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            schemas[channel.topic] = schema.name if schema else ""
            if channel.topic.endswith("data/ros2/pose"):
                pose = json.loads(message.data)
                ros_times.append((pose["t_s"], pose["ros_s"]))
    assert all(r > 0 for _, r in ros_times), "every pose is stamped with the mission's ROS time"
    base = f"opportune/{robots['ros2']}/data/ros2"
    assert counts[f"{base}/sent"] > 10 and counts[f"{base}/heard"] > 10 and counts[f"{base}/pose"] > 50, counts
    assert schemas[f"{base}/sent"] == "opportune.Ros2Sent" and schemas[f"{base}/pose"] == "opportune.Ros2Pose"
    # ROS time followed the mission clock (/clock): as many ROS seconds went by as mission seconds
    (t0, r0), (t1, r1) = ros_times[0], ros_times[-1]
    assert t1 - t0 > 600 and abs((r1 - r0) - (t1 - t0)) < 30, (ros_times[0], ros_times[-1])


def test_the_plan_is_drawn_for_rviz_as_a_marker_array(ros2, domain):
    """A viewer of its own process (plan_viewer.py, as RViz is one) gets the latched plan."""
    robot = ros2()
    task = robot.submit("Lab")
    robot.until("the robot under way", lambda: robot.sent(Ros2Goal))
    viewer = subprocess.Popen([sys.executable, str(Path(__file__).with_name("plan_viewer.py")), "30"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        out, err = viewer.communicate(timeout=60)
    finally:
        if viewer.poll() is None:
            viewer.kill()
            viewer.wait()
    assert viewer.returncode == 0, f"no plan with a route within 30 s (exit {viewer.returncode}): {err[-2000:]}"
    markers = json.loads(out.strip().splitlines()[-1])
    spheres = [m for m in markers if m["ns"] == "locations" and m["type"] == "sphere"]
    labels = {m["text"] for m in markers if m["ns"] == "labels"}
    assert len(spheres) == 20 and {"Home", "Lab", "Corridor2"} <= labels
    assert all(m["frame_id"] == "map" for m in markers[1:])
    running = [m for m in markers if m["ns"] == "running" and m["type"] == "text"]
    assert running and task in running[0]["text"]
    assert robot.failure() is None


def test_up_ros2_drives_a_robot_it_did_not_start(domain, tmp_path):
    """The built-in ros2 deployment, as `opportune up ros2` runs it, and a Nav2 robot started on
    its own (the simulated one, alone: ROS 2 only, on wall time): Opportune's task is done on it.
    One change to the deployment: GoTo visits of 3 s (quick_visits; its speed is 1)."""
    import msgspec

    from opportune.components.launcher.deployment import find_deployment

    built_in = find_deployment("ros2")
    peers = [msgspec.structs.replace(p, config={**p.config, "catalog": str(quick_visits(tmp_path))})
             if p.name == "user" else p for p in built_in.file.peers]  # fmt: skip
    deployment = msgspec.structs.replace(built_in, file=msgspec.structs.replace(built_in.file, peers=peers))

    robot = subprocess.Popen([sys.executable, "-m", "opportune.components.ros2.simrobot", "--wall-time",
                              "--speed-mps", "15"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)  # fmt: skip
    launch = Launch(deployment, robot=f"up-ros2-{domain}", port=0, echo=None)
    try:
        assert robot.stdout is not None and "robot up" in robot.stdout.readline()
        launch.start()
        assert launch.session is not None and launch.clock is not None and launch.speed == 1
        assert not any(p.name in ("rosbot", "world") for p in launch.peers)  # it starts no robot
        with Collector(launch.session, launch.keys, WATCHED, keep=True) as heard, \
                Client(launch.robot, [launch.endpoint]) as client:  # fmt: skip
            now = launch.clock.now_s()
            reply = client.submit(TaskRequest(type="GoTo", owner="Ann", earliest_start_s=now, latest_end_s=now + 3000,
                                              params={"room": "Kitchen"}))  # fmt: skip
            assert isinstance(reply, Accepted), reply
            done = until("the GoTo done", lambda: any(s.task_id == reply.task_id and s.state == "done"
                                                      for s in heard.messages(topics.STATUS)), 120,
                         failed=launch.check)  # fmt: skip
            assert done
            goals = [m.location for m in heard.messages(topics.ROS2_SENT) if isinstance(m, Ros2Goal)]
            assert goals == ["Corridor1", "Kitchen"]
    finally:
        close_and_show(launch)
        robot.send_signal(signal.SIGTERM)
        print(robot.communicate(timeout=30)[0])
        assert robot.returncode == 0


def test_with_route_direct_nav2_gets_the_destination_and_the_poses_pass_the_locations(ros2):
    robot = ros2(navigation={"route": "direct"})
    task = robot.submit("Office102")
    assert robot.ended(task).state == "done"
    goals = [m.location for m in robot.sent(Ros2Goal)]
    assert goals == ["Office102"]  # one Nav2 goal: Nav2 plans the way
    poses = [p for p in robot.heard.messages(topics.NAV_POSE) if p.goal == "Office102"]
    passed = [p.from_location for p in poses]
    assert passed[0] == "Home" and "Corridor1" in passed and poses[-1].status == "arrived"
    assert poses[-1].from_location == "Office102"
