"""``opportune bench limits``: oversized solve requests, and the deployment's own next task.

Anyone on the network may ask a deployment's scheduler (``srv/solve``) as its
task layer does.  Each case sends one request straight to it:

- ``city``: a map of 10,000 locations (100 streets of 100), 200 subtasks, 5 s;
- ``goto1000``: the office map, 1000 visits, 5 s (the command line's case);
- ``overrun``: the office map, ``--overrun`` visits (within the default caps), 5 s;
- ``hour``: the office map, 2000 subtasks, a time limit of 3600 s;

and 0.2 s later submits an ordinary task to the deployment's user layer.  It
reports the time to the solve's reply against its time limit (or "none
within ``--wait-s``"), what the reply was, and how long the deployment's own
task waited until its status said ``scheduled``; first without any oversized
request, as the baseline.  It launches the built-in office deployment (no
recorder), or measures a running one (``--connect``, ``--robot``: another
version, for a before-and-after).  Results: ``bench/results/limits.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import threading
import time
from dataclasses import asdict, dataclass
from typing import Any

import msgspec

from opportune.schemas import topics
from opportune.schemas.map import Edge, Location, Map
from opportune.schemas.solve import (
    CheckFailed,
    SolveOptions,
    SolveReply,
    SolveRequest,
    SolverError,
    entries_of,
)
from opportune.schemas.state import RobotState
from opportune.schemas.task import Subtask

CASES = ("city", "goto1000", "overrun", "hour")


def grid(side: int) -> Map:
    """A side x side grid of locations, 30 s apart."""
    names = [f"L{k}" for k in range(side * side)]
    edges = [Edge(a=names[k], b=names[k + 1], travel_s=30) for k in range(len(names)) if (k + 1) % side]
    edges += [Edge(a=names[k], b=names[k + side], travel_s=30) for k in range(len(names) - side)]
    return Map(name=f"grid{side}", locations=[Location(name=n) for n in names], edges=edges)


def streets(side: int) -> Map:
    """side x side locations: each row a street, the first column the avenue joining them
    (fewer edges than a grid: a wire message holds at most 10,000)."""
    names = [f"L{k}" for k in range(side * side)]
    edges = [Edge(a=names[k], b=names[k + 1], travel_s=30) for k in range(len(names)) if (k + 1) % side]
    edges += [Edge(a=names[r * side], b=names[(r + 1) * side], travel_s=30) for r in range(side - 1)]
    return Map(name=f"streets{side}", locations=[Location(name=n) for n in names], edges=edges)


def visits(building: Map, n: int, latest: tuple[int, int] = (200_000, 400_000), seed: int = 1) -> list[Subtask]:
    """``n`` one-minute visits at random locations, windows long enough for all of them."""
    rng = random.Random(seed)
    places = [loc.name for loc in building.locations]
    out = []
    for k in range(n):
        at = rng.choice(places)
        out.append(
            Subtask(id=f"t{k}.visit", task_id=f"t{k}", type="Visit", owner=f"U{k}", start_location=at,
                    end_location=at, earliest_start_s=0, latest_end_s=rng.randint(*latest), priority=1,
                    operation_s=60)
        )  # fmt: skip
    return out


def case_request(case: str, overrun: int) -> SolveRequest:
    from opportune.components.domain.building import find_map

    office = find_map("office")
    building, n, limit = {
        "city": (streets(100), 200, 5.0),
        "goto1000": (office, 1000, 5.0),
        "overrun": (office, overrun, 5.0),
        "hour": (office, 2000, 3600.0),
    }[case]
    return SolveRequest(
        request_id=f"bench-{case}", map=building, subtasks=visits(building, n),
        state=RobotState(location=building.locations[0].name), now_s=0,
        options=SolveOptions(time_limit_s=limit),
    )  # fmt: skip


@dataclass
class Row:
    case: str
    subtasks: int
    locations: int
    time_limit_s: float
    reply_after_s: float | None  # None: no reply within the wait
    reply: str
    own_task_waited_s: float | None  # the deployment's own task, submitted 0.2 s after


def run(args: argparse.Namespace) -> int:
    from opportune.components.launcher.deployment import find_deployment
    from opportune.components.launcher.launch import Launch

    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    unknown = [c for c in cases if c not in CASES]
    if unknown:
        print(f"error: --cases: no case {', '.join(unknown)} (cases: {', '.join(CASES)})")
        return 2
    launch = None
    if args.connect is None:
        deployment = find_deployment(args.deployment)
        peers = [p for p in deployment.file.peers if p.kind not in ("recorder", "world")]
        deployment = msgspec.structs.replace(deployment, file=msgspec.structs.replace(deployment.file, peers=peers))
        launch = Launch(deployment, robot=f"limits-{os.getpid()}", port=0, echo=None)
        launch.start()
        robot, endpoint = launch.robot, launch.endpoint
    else:
        robot, endpoint = args.robot or "office", args.connect
    try:
        rows = measure(robot, endpoint, cases, args.overrun, args.wait_s)
    finally:
        if launch is not None:
            launch.close()
    for row in rows:
        if row.case == "baseline":
            own = f"{row.own_task_waited_s:.2f} s" if row.own_task_waited_s is not None else "not scheduled in time"
            print(f"baseline, no oversized request: the deployment's next task waited {own}")
            continue
        limit = f"limit {row.time_limit_s:g} s"
        after = f"{row.reply_after_s:.2f} s" if row.reply_after_s is not None else f"none within {args.wait_s:g} s"
        own = f"{row.own_task_waited_s:.2f} s" if row.own_task_waited_s is not None else "not scheduled in time"
        print(f"{row.case:<9} {row.subtasks:>5} subtasks, {row.locations:>5} locations, {limit}: "
              f"reply after {after} ({row.reply}); the deployment's next task waited {own}")  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "limits.json"
    path.write_text(json.dumps({"endpoint": endpoint, "robot": robot, "rows": [asdict(r) for r in rows]}, indent=2))
    print(f"wrote {path}")
    return 0


def measure(robot: str, endpoint: str, cases: list[str], overrun: int, wait_s: float) -> list[Row]:
    from opportune.components.runtime.session import open_session, wait_alive
    from opportune.schemas.codec import decode
    from opportune.schemas.keys import Keys
    from opportune.schemas.status import TaskStatus

    keys = Keys(robot)
    scheduled: dict[str, float] = {}
    lock = threading.Lock()

    def on_status(sample: Any) -> None:
        status = decode(sample.payload.to_bytes(), TaskStatus)
        if status.state in ("scheduled", "running", "done"):
            with lock:
                scheduled.setdefault(status.task_id, time.monotonic())

    rows = []
    with open_session("client", connect=[endpoint]) as session:
        for peer in ("user", "task", "scheduler"):
            if not wait_alive(session, keys.alive(peer), 30):
                raise SystemExit(f"error: no {peer} peer of robot {robot!r} at {endpoint}")
        sub = session.declare_subscriber(keys.of(topics.STATUS), on_status)
        for case in ["baseline", *cases]:
            request = None if case == "baseline" else case_request(case, overrun)
            reply: dict[str, Any] = {}
            asker = None
            if request is not None:
                asker = threading.Thread(target=_ask, args=(session, keys, request, wait_s, reply), daemon=True)
                asker.start()
                time.sleep(0.2)
            submitted = time.monotonic()
            task_id = _submit(session, keys, case)
            deadline = submitted + wait_s
            while task_id is not None and time.monotonic() < deadline:
                with lock:
                    if task_id in scheduled:
                        break
                time.sleep(0.02)
            with lock:
                at = scheduled.get(task_id) if task_id else None
            if asker is not None:
                asker.join(wait_s + 1)
            rows.append(
                Row(
                    case=case,
                    subtasks=len(request.subtasks) if request else 0,
                    locations=len(request.map.locations) if request else 0,
                    time_limit_s=request.options.time_limit_s if request else 0.0,
                    reply_after_s=reply.get("after"),
                    reply=reply.get("what", "-") if request else "no oversized request",
                    own_task_waited_s=(at - submitted) if at is not None else None,
                )
            )
        sub.undeclare()
    return rows


def _ask(session: Any, keys: Any, request: SolveRequest, wait_s: float, out: dict[str, Any]) -> None:
    from opportune.schemas.codec import DecodeError, decode

    sent = time.monotonic()
    payload = msgspec.json.encode(request)
    for reply in session.get(keys.of(topics.SOLVE_SERVICE), payload=payload, timeout=wait_s):
        out["after"] = time.monotonic() - sent
        if reply.ok is not None:
            try:
                r = decode(reply.ok.payload.to_bytes(), SolveReply)
            except DecodeError as exc:
                out["what"] = f"undecodable: {exc}"
                return
            codes = ",".join(sorted({e.code for e in r.errors})) if isinstance(r, CheckFailed | SolverError) else ""
            out["what"] = f"{r.solution_type}{' ' + codes if codes else ''}, {len(entries_of(r))} entries: {r.detail[:140]}"
        else:
            out["what"] = f"error reply: {reply.err.payload.to_string()[:140]}"
        return
    out["what"] = f"no reply within {wait_s:g} s"


def _submit(session: Any, keys: Any, case: str) -> str | None:
    """An ordinary errand for the deployment: its id, once accepted."""
    from opportune.schemas.codec import DecodeError, decode, encode
    from opportune.schemas.pool import Snapshot
    from opportune.schemas.requests import Accepted, GetSnapshot, Submit, TaskLayerReply, UserReply
    from opportune.schemas.task import TaskRequest

    now = 0  # the mission time, from the robot's state in the task layer's snapshot
    for sample in session.get(keys.of(topics.TASK_SERVICE), payload=encode(GetSnapshot()), timeout=10):
        if sample.ok is not None:
            snap = decode(sample.ok.payload.to_bytes(), TaskLayerReply)
            if isinstance(snap, Snapshot) and snap.state is not None:
                now = snap.state.t_s
    request = TaskRequest(type="GoTo", owner=f"Bench{case}", earliest_start_s=now, latest_end_s=now + 7200,
                          params={"room": "Lab"})  # fmt: skip
    for reply in session.get(keys.of(topics.USER_SERVICE), payload=encode(Submit(request=request)), timeout=10):
        if reply.ok is None:
            return None
        try:
            answer = decode(reply.ok.payload.to_bytes(), UserReply)
        except DecodeError:
            return None
        return answer.task_id if isinstance(answer, Accepted) else None
    return None
