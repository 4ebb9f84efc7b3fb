"""`opportune up ros2` on a Nav2 robot written by someone else (tests/integration/foreign_nav2.py).

The robot is a small rclpy program of its own that imports nothing of Opportune and
speaks only Nav2's public interfaces, under a ROS namespace; the deployment is the
built-in ``ros2`` one, pointed at that robot the way the README says (a copy of
deploy/ros2.toml with the bridge's namespace and domain set), run as a person runs it:
``opportune up FILE``.  Real processes, real DDS on loopback
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``), a ``ROS_DOMAIN_ID`` of the test's own.
"""

from __future__ import annotations

import json
import os
import re
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from opportune.components.launcher.client import Client
from opportune.components.ros2.config import ros2_missing
from opportune.schemas.pool import Snapshot
from opportune.schemas.requests import Accepted, Rejected
from opportune.schemas.task import TaskRequest
from tests.conftest import ROOT, until

from .programs import Program, exited_of, up
from .ros2_support import quick_visits, ros_domain

pytestmark = [
    pytest.mark.ros2,
    pytest.mark.slow,
    pytest.mark.skipif(ros2_missing() is not None, reason=f"needs the ros2 extra: {ros2_missing()}"),
]

ROBOT = Path(__file__).with_name("foreign_nav2.py")
CATALOG_LINE = 'config = { map = "office", catalog = "default" }'
BRIDGE_LINE = 'config = { map = "office", poses = "office", namespace = "", discovery_range = "LOCALHOST" }'


@pytest.fixture
def domain() -> Iterator[tuple[int, int]]:
    """Two DDS domains of the test's own: the robot's, and another for the launcher's environment
    (so the bridge meets the robot only through the deployment file's domain_id)."""
    with ros_domain() as robots, ros_domain() as elsewhere:
        yield robots, elsewhere


def pointed_at(tmp_path: Path, namespace: str, domain: int, **more: str) -> Path:
    """deploy/ros2.toml, copied and pointed at the robot as the README says: its namespace and domain."""
    text = (ROOT / "deploy" / "ros2.toml").read_text()
    assert BRIDGE_LINE in text, "deploy/ros2.toml's bridge config changed: change this test (and the README)"
    extra = "".join(f", {k} = {v}" for k, v in more.items())
    line = (f'config = {{ map = "office", poses = "office", namespace = "{namespace}", domain_id = {domain}, '
            f'discovery_range = "LOCALHOST"{extra} }}')  # fmt: skip
    # one change beyond the README's: GoTo visits of 3 s (ros2_support.quick_visits)
    catalog = quick_visits(tmp_path)
    assert CATALOG_LINE in text, "deploy/ros2.toml's user config changed: change this test"
    text = text.replace(CATALOG_LINE, CATALOG_LINE.replace('"default"', json.dumps(str(catalog))))
    path = tmp_path / "my-robot.toml"
    path.write_text(text.replace(BRIDGE_LINE, line))
    return path


def state_of(client: Client, task_id: str) -> str | None:
    snap = client.snapshot()
    assert isinstance(snap, Snapshot), snap
    return next((t.state for t in snap.pool.tasks if t.task.id == task_id), None)


def reason_of(client: Client, task_id: str) -> str:
    snap = client.snapshot()
    assert isinstance(snap, Snapshot), snap
    return next(t.reason for t in snap.pool.tasks if t.task.id == task_id)


def run_on_foreign_robot(tmp_path: Path, domains: tuple[int, int], *, action: bool,
                         env: dict[str, str] | None = None, **bridge: str) -> None:  # fmt: skip
    """GoTo the Kitchen done on the foreign robot; a GoTo the Lab cancelled on its way, which
    reaches the robot as cancel_goal of the goal it was driving; a GoTo Office101, whose goal
    the robot aborts: the task is cancelled with Nav2's outcome in the reason."""
    domain, elsewhere = domains
    namespace = f"/foreign{domain}"
    dds = {"ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", **(env or {})}
    robot = Program("foreign nav2", [sys.executable, str(ROBOT), "--namespace", namespace, "--start", "-30", "0",
                                     "--speed-mps", "15", "--abort-near", "0", "60",
                                     *(["--action"] if action else [])],
                    env=dds)  # fmt: skip
    opportune = None
    try:
        robot.wait_for(r"^robot up", 60)
        deployment = pointed_at(tmp_path, namespace, domain, **bridge)
        name = f"foreign-{domain}"
        # the bridge's domain comes from the file: the launcher's environment names another
        launcher_env = {**(env or {}), "ROS_DOMAIN_ID": str(elsewhere), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        opportune = up(deployment, name, cwd=tmp_path, env=launcher_env)
        port = opportune.wait_for(rf"up: robot {name} at tcp/127\.0\.0\.1:(\d+)", 120, running=[robot]).group(1)
        alive = exited_of([robot, opportune])
        seen = f"Nav2 seen: {namespace}/" + ("navigate_to_pose," if action else "goal_pose,")
        assert opportune.find(re.escape(seen)), opportune.text  # the bridge found the robot before saying it was ready
        with Client(name, [f"tcp/127.0.0.1:{port}"]) as client:
            told = client.clock()
            assert not isinstance(told, Rejected), told
            now = told.clock.now_s()

            def submit(room: str) -> str:
                request = TaskRequest(type="GoTo", owner="Ann", earliest_start_s=now, latest_end_s=now + 3000,
                                      params={"room": room})  # fmt: skip
                reply = client.submit(request)
                assert isinstance(reply, Accepted), reply
                return reply.task_id

            kitchen = submit("Kitchen")
            until("the GoTo Kitchen done", lambda: state_of(client, kitchen) == "done", 120, failed=alive,
                  seen=lambda: robot.text)  # fmt: skip
            goals = [m.group(1) for line in robot.lines if (m := re.match(r"goal (\w+) to \((\S+), (\S+)\) in map", line))]
            assert len(goals) == 2, robot.text  # Corridor1, then the Kitchen: both goals in frame map
            assert robot.find(r"goal \w+ to \(0\.00, -30\.00\) in map"), robot.text  # the Kitchen's pose
            assert not robot.find("cancel_goal"), robot.text

            mark = len(robot.lines)
            lab = submit("Lab")
            robot.wait_for(r"^goal \w+ to \(30\.00, 0\.00\)", 60, since=mark)  # under way: Corridor1 passed
            driving = [m.group(1) for line in robot.lines[mark:] if (m := re.match(r"goal (\w+) ", line))][-1]
            cancelled = client.cancel(lab, "not today")
            assert isinstance(cancelled, Accepted), cancelled
            until("the GoTo Lab cancelled", lambda: state_of(client, lab) == "cancelled", 60, failed=alive)
            hit = robot.wait_for(r"^cancel_goal (\w+): (\d+) canceling", 30, since=mark)
            assert hit.group(1) == driving and hit.group(2) == "1", robot.text  # the goal it was driving
            assert "not today" in reason_of(client, lab)

            office = submit("Office101")
            until("the GoTo Office101 cancelled", lambda: state_of(client, office) == "cancelled", 60, failed=alive)
            why = reason_of(client, office)
            assert "Nav2 aborted the goal to Office101" in why and "ABORTED" in why, why
            if action:  # the action's result: Nav2's own word on why
                assert "error_code 9000: no way to (0.00, 60.00)" in why, why
        # AMCL is on the graph: odometry (frame odom, its origin where the robot started) never placed the robot
        assert not opportune.find("in frame .odom."), opportune.text
    finally:
        code = opportune.stop(shown=120) if opportune is not None else None
        robot.stop()
    assert code == 0, "opportune up did not stop cleanly on Ctrl-C"
    # the deployment's recording holds what the robot said: the abort, and through the action its result
    heard = recorded(tmp_path, "data/ros2/heard")
    assert any(m.get("status") == "ABORTED" and m.get("send") for m in heard), heard[-5:]
    if action:
        results = [m for m in heard if "said" in m]
        assert any(r["status"] == "ABORTED" and r["said"] == "error_code 9000: no way to (0.00, 60.00)"
                   for r in results), results  # fmt: skip
        assert any(r["status"] == "SUCCEEDED" for r in results), results


def recorded(folder: Path, key: str) -> list[dict]:
    """Every message on ``key`` in the recordings under ``folder``, read by the official MCAP reader."""
    from mcap.reader import make_reader

    out: list[dict] = []
    for path in sorted(folder.rglob("*.mcap")):
        with open(path, "rb") as f:
            out += [json.loads(m.data) for _, channel, m in make_reader(f).iter_messages() if channel.topic.endswith(key)]
    assert out, f"nothing on {key} in {sorted(folder.rglob('*.mcap'))}"
    return out


def test_opportune_up_ros2_drives_a_nav2_robot_written_by_someone_else(domain, tmp_path):
    run_on_foreign_robot(tmp_path, domain, action=False)


@pytest.fixture(scope="session")
def nav2_msgs(tmp_path_factory: pytest.TempPathFactory) -> str:
    """An install prefix where nav2_msgs' NavigateToPose imports: $OPPORTUNE_NAV2_MSGS, else built
    now from tests/fixtures/nav2_msgs (there is no nav2_msgs wheel); the test skips, saying why, if neither."""
    from .nav2_msgs_build import build, why_not

    given = os.environ.get("OPPORTUNE_NAV2_MSGS", "")
    if given:
        why = why_not(given)
        if why:
            pytest.fail(f"OPPORTUNE_NAV2_MSGS={given}: {why}")
        return given
    prefix = tmp_path_factory.mktemp("nav2_msgs")
    why = build(prefix / "install", prefix / "build")
    if why:
        pytest.skip(f"nav2_msgs (no registry wheel) could not be built here: {why}")
    return str(prefix / "install")


def test_through_the_navigate_to_pose_action_where_nav2_msgs_is_there(domain, tmp_path, nav2_msgs):
    """The action path: the bridge sends each goal through NavigateToPose (goal_via = "action") to
    the robot's action server (rclpy's: it publishes the status and serves cancel_goal itself)."""
    from .nav2_msgs_build import environment_of

    run_on_foreign_robot(tmp_path, domain, action=True, env=environment_of(nav2_msgs), goal_via='"action"')
