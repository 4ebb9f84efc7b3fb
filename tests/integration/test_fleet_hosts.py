"""A fleet of ten robots over three hosts, through `opportune router`, with one
host's link cut mid-mission (docs/fleet.md, "Over several hosts").

Each host is a network namespace with its own address (tests/integration/
netns.py), as in test_multihost: host a runs the fleet layer and four robots,
b and c three each (tests/fixtures/fleet-hosts.toml, a [robots] template with
hosts).  Ten requests, one to the room each robot stands in, go to the robot
standing there; then host c's link is cut while its robots' tasks wait for
their windows, which open during the cut.  The fleet stops asking c's robots
(their tokens are gone) and gives the requests made during the cut to the
others; c's robots keep their tasks and do them out of reach, and once the
link is back the fleet learns from their pools that they are done.  Nothing
accepted is lost: every task the fleet accepted ends done, each robot's
executed chain passes the validator, and no launcher restarted anything.

Skipped, with the reason, where network namespaces cannot be made."""

from __future__ import annotations

import json
import signal
import sys
import time

import pytest

from opportune.components.domain.building import find_map
from opportune.components.launcher.deployment import load_deployment
from opportune.components.verify.validator import validate
from opportune.schemas.codec import decode
from opportune.schemas.fleet import Assignment
from opportune.schemas.pool import Snapshot
from opportune.schemas.state import RobotState
from opportune.schemas.status import TaskStatus
from tests.conftest import ROOT, until
from tests.integration.netns import ROUTER_ADDRESS, network, why_not
from tests.integration.programs import OPPORTUNE, Program, exited_of

pytestmark = pytest.mark.slow  # every test here starts processes

REASON = why_not()
FILE = ROOT / "tests" / "fixtures" / "fleet-hosts.toml"
FLEET = "fleet10"
CUT_S = 8.0  # host c's link down this long (16 mission minutes at x120): more than the 2 s lease
OPENS_S = 600  # the first requests' windows open this long (mission) after they are made: during the cut
TERMINAL = {"done", "cancelled", "rejected"}


class Heard:
    """What the driver on host a printed, decoded."""

    def __init__(self, driver: Program) -> None:
        self.driver = driver

    def records(self, kind: str) -> list[dict]:
        return [json.loads(x) for x in list(self.driver.lines) if x.startswith(f'{{"kind": "{kind}"')]

    def statuses(self) -> list[tuple[float, TaskStatus]]:
        return [
            (r["wall"], decode(json.dumps(r["payload"]).encode(), TaskStatus)) for r in self.records("status")
        ]

    def last(self) -> dict[str, str]:
        return {s.task_id: s.state for _, s in self.statuses()}

    def assignments(self) -> list[Assignment]:
        return [decode(json.dumps(r["payload"]).encode(), Assignment) for r in self.records("assignments")]

    def replies(self) -> list[dict]:
        return self.records("reply")

    def snapshot(self, robot: str) -> Snapshot:
        (record,) = [r for r in self.records("snapshot") if r["robot"] == robot][-1:]
        return decode(json.dumps(record["payload"]).encode(), Snapshot)


def submit(driver: Program, heard: Heard, room: str, start: int, end: int, priority: int) -> dict:
    count = len(heard.replies())
    driver.send(f"submit {room} {start} {end} {priority}")
    until(f"the reply to a GoTo {room}", lambda: len(heard.replies()) > count, 60, failed=exited_of([driver]))
    return heard.replies()[count]


@pytest.mark.skipif(REASON is not None, reason=f"network namespaces: {REASON}")
def test_ten_robots_over_three_hosts_keep_their_tasks_through_a_cut_link(tmp_path):
    deployment = load_deployment(FILE)
    starts = {p.robot: p.config["start"] for p in deployment.file.peers if p.kind == "subtask"}
    host_of: dict[str, str | None] = {}
    for p in deployment.file.peers:
        if p.kind == "task":
            assert p.robot is not None, "a task layer is some robot's"
            host_of[p.robot] = p.host
    cut_off = sorted((r for r, h in host_of.items() if h == "c"), key=lambda r: int(r[1:]))
    assert len(starts) == 10 and cut_off == ["q3", "q6", "q9"]
    programs: list[Program] = []

    def start(name: str, host: str, argv: list[str], stdin: bool = False) -> Program:
        program = Program(name, [*net.run_in(host), *argv], cwd=tmp_path, env={"PYTHONPATH": str(ROOT)}, stdin=stdin)
        programs.append(program)
        return program

    with network(["a", "b", "c"]) as net:
        try:
            router = start(
                "router", "router", [*OPPORTUNE, "router", "--listen", f"tcp/{ROUTER_ADDRESS}:7447"]
            )
            router.wait_for("listening on")
            launchers = [start(h, h, [*OPPORTUNE, "up", str(FILE), "--host", h]) for h in ("a", "b", "c")]
            for launcher in launchers:
                launcher.wait_for(r"deployment \S+ \(host \w+, connected to .*\) up:", timeout_s=180)
            driver = start("driver", "a", [sys.executable, "-m", "tests.integration.fleet_driver", FLEET,
                                           f"tcp/127.0.0.1:{deployment.file.port}"], stdin=True)  # fmt: skip
            driver.wait_for('"kind": "ready"', 60)
            heard = Heard(driver)

            # One request to the room each robot stands in, its window opening in 5 s (real).
            first = {robot: submit(driver, heard, room, OPENS_S, OPENS_S + 2400, 1 + k % 5)
                     for k, (robot, room) in enumerate(sorted(starts.items()))}  # fmt: skip
            for robot, reply in first.items():
                answer = reply["payload"]
                assert answer["type"] == "accepted" and answer["robot"] == robot, (robot, reply)
            # Host c cut off before its robots' windows open: they run their tasks out of reach.
            mark = len(router.lines)
            cut_at = time.time()
            net.cut("c")
            for robot in cut_off:
                router.wait_for(rf"opportune/{robot}/alive/task down", 30, since=mark)
            # the fleet's host hears the same drops through its own launcher
            time.sleep(1.0)
            during = [submit(driver, heard, starts[robot], 0, 2400, 3) for robot in cut_off]
            until("the cut to last", lambda: time.time() - cut_at >= CUT_S, CUT_S + 10, failed=exited_of(programs))
            mark = len(router.lines)
            restored_at = time.time()
            net.restore("c")
            for robot in cut_off:
                router.wait_for(rf"opportune/{robot}/alive/user up", 30, since=mark)
            accepted = [
                r["payload"]["task_id"]
                for r in [*first.values(), *during]
                if r["payload"]["type"] == "accepted"
            ]

            def over() -> bool:
                last = heard.last()
                return all(last.get(t) in TERMINAL for t in accepted)

            until("every accepted task to end", over, 120, failed=exited_of(programs))
            for robot in [*cut_off, FLEET]:
                driver.send(f"snapshot {robot}")
            until("the snapshots", lambda: len(heard.records("snapshot")) >= len(cut_off) + 1, 60,
                  failed=exited_of(programs))
        finally:
            codes = {p.name: p.stop(signal.SIGTERM, 20, shown=300) for p in reversed(programs)}

    # The requests made during the cut went to reachable robots, without asking c's.
    assignments = heard.assignments()
    for reply in during:
        answer = reply["payload"]
        assert answer["type"] == "accepted" and host_of[answer["robot"]] != "c", reply
        a = next(a for a in assignments if a.task_id == answer["task_id"] and a.action == "assign")
        silent = [q for q in a.quotes if q.robot in cut_off]
        assert len(silent) == 3 and all(
            q.cost is None and q.detail.startswith("not reachable") for q in silent
        )
    print(
        "fleet over hosts: submits during the cut answered in", [round(r["took_s"], 3) for r in during], "s"
    )
    # Nothing accepted is lost: every task ends done, c's kept on their robots (no move).
    assert len(accepted) == 13
    last = heard.last()
    assert all(last[t] == "done" for t in accepted), {t: last[t] for t in accepted}
    moved = {a.task_id for a in assignments if a.action in ("move", "drop")}
    kept = [first[r]["payload"]["task_id"] for r in cut_off]
    assert not moved & set(kept), moved
    fleet_pool = heard.snapshot(FLEET)
    assert {p.task.id for p in fleet_pool.pool.tasks} == set(accepted)
    assert {p.state for p in fleet_pool.pool.tasks} == {"done"}
    # The fleet heard of c's tasks' end only after the link was back (their statuses crossed no cut link).
    for task_id in kept:
        done_at = min(wall for wall, s in heard.statuses() if s.task_id == task_id and s.state == "done")
        assert done_at > restored_at, task_id
    # ... from the robots' pools, asked once each robot was back (the fleet's log, on host a)
    for robot in cut_off:
        assert launchers[0].find(rf"user \| .*{robot} is back: 1 of our tasks there, .*done"), robot
    # Each cut-off robot did its task, out of reach, and its executed chain is valid.
    for robot in cut_off:
        snap = heard.snapshot(robot)
        executed = snap.pool.executed
        assert executed and [p.state for p in snap.pool.tasks] == ["done"], robot
        subtasks = [s for p in snap.pool.tasks for s in p.task.subtasks]
        start_state = RobotState(location=starts[robot])
        assert validate(subtasks, find_map("office"), start_state, executed[0].start_s, executed) == [], robot
    for launcher in launchers:
        assert codes[launcher.name] == 0, f"{launcher.name} exited {codes[launcher.name]}"
        assert launcher.find(r"^(peer \S+ .*(restart \d+ of|is gone)|error:)") is None, launcher.name
