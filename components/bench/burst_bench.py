"""``opportune bench burst``: a burst of requests, each answered, few solves.

It launches a deployment (the built-in ``office`` by default, without its
recorder), then sends ``--requests`` submissions to ``srv/user`` spread evenly
over ``--over-s`` seconds, every one a non-blocking query, and reports:

- how many were answered (accepted, or rejected with which reason), none lost;
- the reply latency (from sending to the answer): median, 99th percentile, max;
- how many solves the task layer sent meanwhile (it publishes each request on
  ``data/solve/request``): coalesced, they are few, not one per request;
- once the last answer is in, how long until every accepted task is scheduled.

``--limits`` also times the scheduler alone against its time limit on pools of
growing size (the limit is the caller's promise: a reply within it).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import threading
import time
from collections import Counter
from collections.abc import Callable

import msgspec
import zenoh

from opportune.schemas import topics


def _requests(n: int, now: int, seed: int, client: str | None = None) -> list[dict]:
    """Errands for the whole day, of the catalog's kinds; every tenth one asks
    for an unknown person, so rejections for a reason are part of the burst."""
    from opportune.components.domain.building import find_map

    people = sorted(find_map("office").people)
    rooms = ["Lab", "Office101", "Office102", "Office201", "MailRoom", "Kitchen"]
    rng = random.Random(seed)
    out = []
    for k in range(n):
        if k % 10 == 9:
            kind, params = "DeliverMessage", {"person": f"Nobody{k}"}
        elif k % 2:
            kind, params = "DeliverMessage", {"person": rng.choice(people)}
        else:
            kind, params = "GoTo", {"room": rng.choice(rooms)}
        request = {
            "type": kind,
            "owner": f"user{k}",
            "earliest_start_s": now,
            "latest_end_s": now + 86_400,
            "priority": rng.randint(1, 10),
            "params": params,
        }
        out.append({"type": "submit", "request": request, **({"client": client} if client else {})})
    return out


def run(args: argparse.Namespace) -> int:
    from opportune.components.launcher.client import Client
    from opportune.components.launcher.deployment import find_deployment
    from opportune.components.launcher.launch import Launch
    from opportune.schemas.codec import decode
    from opportune.schemas.pool import Snapshot
    from opportune.schemas.requests import Accepted, Rejected, UserReply

    d = find_deployment(args.deployment)
    peers = [p for p in d.file.peers if p.kind not in ("recorder", "world")]
    d = msgspec.structs.replace(d, file=msgspec.structs.replace(d.file, peers=peers, record=False, port=0))
    sent: dict[int, float] = {}
    answered: dict[int, tuple[float, str]] = {}
    solves: list[float] = []
    lock = threading.Lock()
    with Launch(d, robot=f"burst-{os.getpid()}", port=0, echo=None) as launch, Client(
        launch.robot, [launch.endpoint]
    ) as client:
        session = client.session
        assert session is not None and launch.clock is not None
        if not client.wait_for("user"):
            print("error: the user layer is not visible")
            return 1
        sub = session.declare_subscriber(
            launch.keys.of(topics.SOLVE_REQUEST), lambda _s: solves.append(time.perf_counter())
        )
        client_name = getattr(args, "client", None)
        bodies = [json.dumps(b).encode()
                  for b in _requests(args.requests, launch.clock.now_s(), args.seed, client_name)]  # fmt: skip
        key = launch.keys.of(topics.USER_SERVICE)

        def on_reply(k: int) -> Callable[[zenoh.Reply], None]:
            def callback(reply: zenoh.Reply) -> None:
                t = time.perf_counter()
                try:
                    got = decode(reply.ok.payload.to_bytes(), UserReply) if reply.ok is not None else None
                except Exception:
                    got = None
                what = (
                    "accepted"
                    if isinstance(got, Accepted)
                    else (got.errors[0].code if isinstance(got, Rejected) and got.errors else "error reply")
                )
                with lock:
                    answered.setdefault(k, (t, what))

            return callback

        print(f"sending {args.requests} requests over {args.over_s:g} s to {key} ...", flush=True)
        start = time.perf_counter()
        for k, body in enumerate(bodies):
            due = start + args.over_s * k / max(1, args.requests)
            while (wait := due - time.perf_counter()) > 0:
                time.sleep(min(wait, 0.001))
            sent[k] = time.perf_counter()
            session.get(key, payload=body, encoding="application/json", handler=on_reply(k), timeout=60)
        sent_s = time.perf_counter() - start
        deadline = time.monotonic() + 90
        while len(answered) < len(bodies) and time.monotonic() < deadline:
            failure = launch.check()
            if failure:
                print(f"error: {failure}")
                return 1
            time.sleep(0.01)
        other: str | None = None
        if client_name:  # as soon as the burst is answered: is another client still served?
            from opportune.schemas.requests import Submit
            from opportune.schemas.task import TaskRequest

            now = launch.clock.now_s()
            asked = TaskRequest(type="GoTo", owner="someone-else", earliest_start_s=now, latest_end_s=now + 86_400,
                                params={"room": "Lab"})  # fmt: skip
            raw = client._ask(topics.USER_SERVICE, Submit(request=asked, client=f"{client_name}-other"))
            other = "accepted" if isinstance(raw, Accepted) else (
                raw.errors[0].code if isinstance(raw, Rejected) and raw.errors else "error reply")
        last_answer = max((t for t, _ in answered.values()), default=start)
        solves_in_burst = sum(1 for t in solves if t <= last_answer)
        accepted = {k for k, (_, what) in answered.items() if what == "accepted"}
        # until every accepted task is in a schedule
        settled_s = None
        while time.monotonic() < deadline:
            snap = client.snapshot()
            if isinstance(snap, Snapshot):
                states = Counter(p.state for p in snap.pool.tasks)
                if states.get("accepted", 0) == 0 and len(snap.pool.tasks) >= len(accepted):
                    settled_s = time.perf_counter() - last_answer
                    break
            time.sleep(0.05)
        sub.undeclare()
    latencies = sorted(answered[k][0] - sent[k] for k in answered)
    reasons = Counter(what for _, what in answered.values())
    p99 = latencies[min(len(latencies) - 1, int(0.99 * len(latencies)))] if latencies else float("nan")
    result = {
        "requests": args.requests,
        "sent_over_s": round(sent_s, 3),
        "answered": len(answered),
        "unanswered": args.requests - len(answered),
        "answers": dict(reasons),
        "latency_ms": {
            "median": round(1000 * statistics.median(latencies), 1) if latencies else None,
            "p99": round(1000 * p99, 1),
            "max": round(1000 * latencies[-1], 1) if latencies else None,
        },
        "solves_until_last_answer": solves_in_burst,
        "solves_in_all": len(solves),
        "all_accepted_scheduled_after_s": None if settled_s is None else round(settled_s, 2),
    }
    if other is not None:
        result["client"] = client_name
        result["another_client_after"] = other
    print(
        f"{len(answered)}/{args.requests} answered ({', '.join(f'{n} {w}' for w, n in reasons.most_common())}); "
        f"sent in {sent_s:.2f} s; reply latency median {result['latency_ms']['median']} ms, "
        f"p99 {result['latency_ms']['p99']} ms, max {result['latency_ms']['max']} ms"
    )
    print(
        f"solves: {solves_in_burst} while answering, {len(solves)} in all; every accepted task scheduled "
        f"{'after ' + format(settled_s, '.2f') + ' s' if settled_s is not None else 'NOT within 90 s'} "
        "after the last answer"
    )
    if other is not None:
        print(f"every request from client {client_name!r}; then another client's request: {other}")
    if args.limits:
        result["limits"] = _limits()
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "burst.json").write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out / 'burst.json'}")
    return 0 if not result["unanswered"] else 1


def _limits() -> list[dict]:
    """The scheduler alone: reply time against a 2 s limit as pools grow."""
    from opportune.components.bench.generate import PoolGenerator
    from opportune.components.scheduler import plan
    from opportune.components.verify.validator import validate
    from opportune.schemas.solve import SolveOptions, entries_of

    options = SolveOptions(time_limit_s=2.0, gap=0.05)
    rows = []
    for n in (20, 50, 100, 150, 200, 300):
        pool = PoolGenerator().pool(n, 1, horizon_min=max(240, 8 * n))
        t = time.perf_counter()
        reply = plan(pool.subtasks, pool.map, pool.state, 0, options)
        wall = time.perf_counter() - t
        valid = not entries_of(reply) or validate(pool.subtasks, pool.map, pool.state, 0, entries_of(reply)) == []
        rows.append({"subtasks": n, "limit_s": 2.0, "reply_s": round(wall, 2), "solution": reply.solution_type,
                     "method": reply.method, "valid": valid})  # fmt: skip
        print(f"  {n:4d} subtasks: reply after {wall:.2f} s (limit 2 s): {reply.solution_type} by {reply.method}"
              f"{'' if valid else ' INVALID'}", flush=True)  # fmt: skip
    return rows
