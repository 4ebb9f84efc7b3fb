"""The client subcommands of a running deployment: submit, cancel, status.

Each finds the deployment as :mod:`.discovery` says (no ``--connect`` needed
on the machine that runs it), asks through :class:`~.client.Client` and says
times both ways, the building's time of day and mission time, when the
deployment's day is known: its state file says it, else its launcher does
over the wire (``srv/clock``, for a client on another machine).

``submit`` is honest: it waits for the task's first decision (scheduled,
with the expected start and end; or cancelled or rejected, and why) and
prints it; ``--no-wait`` returns once the deployment has accepted the task.
Exit codes: components/exits.py (docs/errors.md).
"""

from __future__ import annotations

import argparse
import queue
import re
import sys
import time
import uuid
from pathlib import Path
from typing import Any

import msgspec

from opportune.components.errors import InputError
from opportune.components.exits import EXIT_FAILED, EXIT_OK, refusal_code
from opportune.components.runtime.clock import MissionClock, plural
from opportune.components.runtime.timeofday import (
    MissionDay,
    TimeError,
    annotate,
    read_deadline,
    read_instant,
    read_window,
    say_span,
    say_time,
)
from opportune.components.task.lateness import minutes_late
from opportune.schemas import topics
from opportune.schemas.codec import DecodeError, decode, encode, validation_place
from opportune.schemas.common import Error
from opportune.schemas.names import NAME_WHOLE, NAME_WORDS
from opportune.schemas.pool import Snapshot
from opportune.schemas.requests import Accepted, History, Rejected
from opportune.schemas.status import TaskStatus
from opportune.schemas.task import TaskRequest

from .arguments import count, positive_seconds, robot_name, zenoh_endpoint
from .discovery import Target, resolve

DECIDED = {"scheduled", "running", "done", "cancelled", "rejected"}  # a first decision; "accepted" is not one


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    s = sub.add_parser(
        "submit",
        help="submit a task to a running deployment and wait for its first decision",
        description="Submit a task; by default wait until it is scheduled (with its expected start\n"
        "and end), cancelled or rejected (and why), and say so.\n"
        "Exit 0 scheduled, 1 cancelled or no decision in time, 3 no deployment reached, 4 rejected.\n"
        "A submit that gets no answer is sent again with the same request id (--attempts): the\n"
        "user layer answers a retry as it did the first, so none makes a second task.",
        epilog="examples:\n"
        "  opportune submit DeliverDrink --owner Alice --param person=Alice --window +0:+900 --priority 10\n"
        "  opportune submit GoTo --owner Ann --param room=Lab --by 10:30\n"
        "  opportune submit GoTo --owner Ann --param room=Lab --by 'tomorrow 09:00' --request-id ann-lab-1\n"
        "  opportune submit GoTo --owner Ann --param room=Lab --window 10:00-10:30 --no-wait",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    s.add_argument(
        "type", nargs="?", help="the catalog task type: DeliverDrink, GoTo, ... (opportune list types)"
    )
    s.add_argument("--owner", help="who asks, e.g. Alice (required unless --file)")
    s.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="K=V",
        help="a parameter of the type, e.g. person=Alice or room=Lab (repeat; opportune list types)",
    )
    when = s.add_mutually_exclusive_group()
    when.add_argument(
        "--window",
        metavar="WINDOW",
        help="earliest start and latest end: 10:00-10:30 (times of day in the deployment's zone; "
        "23:00-01:00 ends the next day), tomorrow 09:00-10:30 (on a named day: today, tomorrow, "
        "monday...), +0:+900 or +0:+15m (from now), 0:900 (mission seconds), or START/END of any "
        "of these or ISO 8601 (2026-12-16T09:00)",
    )
    when.add_argument(
        "--by", metavar="TIME", help="from now until TIME: 10:30, tomorrow 09:00, friday 18:00, +15m, +2d, "
        "+900 or 2026-12-15T10:30 (times of day on the building's clock, daylight-saving changes included)"
    )
    s.add_argument(
        "--serve-from",
        metavar="TIME",
        help="the service starts no sooner (\"at reception, not before 10:00\"): the robot may arrive early "
        "and waits; for the type's serving subtask (the meeting, the hand-over); times as for --by",
    )
    s.add_argument(
        "--serve-by",
        metavar="TIME",
        help="the robot has arrived to serve by TIME (the latest service start); times as for --by",
    )
    s.add_argument(
        "--priority",
        type=int,
        metavar="P",
        help="1 (least) to 1000; the schedule minimizes the sum of priority x end time, so a higher "
        "priority is done sooner and cancelled last (default: the type's, opportune list types)",
    )
    s.add_argument("--file", type=Path, help="a TaskRequest as JSON instead of the options above")
    s.add_argument(
        "--no-wait", action="store_true", help="return once accepted, without waiting for the first decision"
    )
    s.add_argument(
        "--wait",
        type=positive_seconds,
        default=60.0,
        metavar="S",
        help="how long to wait for the first decision, in real seconds (default 60)",
    )
    s.add_argument(
        "--request-id",
        metavar="ID",
        help="the submit's request id (default: a new one, random): a submit sent again with the same "
        "id gets the first one's answer and makes no second task (letters, digits, _.:- ; up to 64)",
    )
    s.add_argument(
        "--attempts",
        type=count(1),
        default=3,
        metavar="N",
        help="how often to send the submit, with the same request id, while no answer comes within "
        "--timeout (default 3): safe, as a retry never makes a second task",
    )
    client_options(s)
    s.set_defaults(run=_submit)

    c = sub.add_parser(
        "cancel",
        help="cancel a task of a running deployment",
        epilog='examples:\n  opportune cancel t2-GoTo\n  opportune cancel t1-DeliverDrink --reason "Alice left"',
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    c.add_argument("task", help="the task id, as submit printed it (t3-DeliverDrink)")
    c.add_argument(
        "--reason",
        default="cancelled from the command line",
        help="why, as the task's status will say (default: cancelled from the command line)",
    )
    client_options(c)
    c.set_defaults(run=_cancel)

    st = sub.add_parser(
        "status",
        help="the pool, the schedule and the robot of a running deployment",
        epilog="examples:\n  opportune status\n  opportune status --deployment fleet --robot r2\n"
        "  opportune status --json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    client_options(st)
    st.set_defaults(run=_status)


def client_options(p: argparse.ArgumentParser, identity: str = "client") -> None:
    """How a client finds and joins a deployment (components/launcher/discovery.py)."""
    p.add_argument(
        "--deployment",
        metavar="NAME",
        help="which running deployment (office, demo, or a file); default: the one running here",
    )
    p.add_argument(
        "--robot", type=robot_name, help="the robot namespace (default: $OPPORTUNE_ROBOT, else the running deployment's)"
    )
    p.add_argument(
        "--connect",
        action="append",
        type=zenoh_endpoint,
        metavar="ENDPOINT",
        help="e.g. tcp/127.0.0.1:7460 (repeat; default: $OPPORTUNE_CONNECT, else where the deployment "
        "running here listens)",
    )
    p.add_argument(
        "--timeout", type=positive_seconds, default=10.0, metavar="S", help="how long to wait for an answer (default 10)"
    )
    p.add_argument("--json", action="store_true", help="print the replies as JSON (one object per line)")
    p.add_argument(
        "--zenoh", metavar="PROFILE", help="the client's Zenoh profile (default: the deployment's)"
    )
    p.add_argument(
        "--credentials", metavar="DIR", help="under a security profile: ca.pem and your own credentials"
    )
    p.add_argument("--identity", default=identity, help=f"your name in --credentials (default {identity})")


def target_of(args: argparse.Namespace) -> Target:
    return resolve(
        deployment=args.deployment,
        robot=args.robot,
        connect=args.connect,
        profile=args.zenoh,
        credentials=args.credentials,
    )


def client_of(target: Target, args: argparse.Namespace) -> Any:
    from .client import Client

    return Client(
        target.robot,
        target.connect,
        timeout_s=args.timeout,
        profile=target.profile,
        credentials=target.credentials or "",
        identity=args.identity,
    )


# -- submit ---------------------------------------------------------------------
def request_of(args: argparse.Namespace, now_of: Any, day: Any) -> TaskRequest:
    """The TaskRequest of the command line (or ``--file``); every fault at once."""
    if args.file is not None:
        try:
            return decode(args.file.read_bytes(), TaskRequest)
        except OSError as exc:
            raise InputError(Error(code="unreadable_file", detail=str(exc), where=str(args.file))) from None
        except DecodeError as exc:
            raise InputError(
                Error(code=exc.error.code, detail=exc.error.detail, where=f"{args.file} {exc.error.where}")
            ) from None
    errors = []
    if not args.type:
        errors.append(Error(code="missing_type", detail="give a task type or --file", where="command line"))
    if not args.owner:
        errors.append(Error(code="missing_owner", detail="--owner is required", where="command line"))
    params = {}
    for item in args.param:
        key, eq, value = item.partition("=")
        if not eq:
            errors.append(Error(code="bad_param", detail=f"--param {item!r} is not K=V", where="--param"))
        params[key] = value
    start, end = 0, 0
    window_option = "--window" if args.window else "--by"
    if args.window or args.by:
        option = window_option
        try:
            read = read_window if args.window else read_deadline
            text = args.window or args.by
            now = now_of() if _needs_now(text) else 0.0
            start, end = read(text, now, day)
            # +900:+0 is no window, whatever now is; a start clamped to mission time 0 (08:00-09:00
            # when mission time 0 is 10:00) is a window over, said below
            if end <= start and start > 0 and args.window:
                errors.append(
                    Error(
                        code="reversed_window",
                        detail=f"{option} {text} ends ({say_time(end, day)}) before it starts ({say_time(start, day)})",
                        where=option,
                    )
                )
            elif day is not None and end <= now:
                errors.append(
                    Error(
                        code="window_over",
                        detail=f"{option} {text} ends at {say_time(end, day)}, before now ({say_time(now, day)})",
                        where=option,
                    )
                )
        except TimeError as exc:
            errors.append(Error(code="bad_window", detail=str(exc), where=option))
    else:
        errors.append(
            Error(
                code="missing_window",
                detail="give --window START-END (10:00-10:30, +0:+900) or --by TIME",
                where="command line",
            )
        )
    service: dict[str, int] = {}
    for option, value, field in (("--serve-from", args.serve_from, "earliest_service_s"),
                                 ("--serve-by", args.serve_by, "latest_service_s")):  # fmt: skip
        if value:
            try:
                service[field] = max(0, round(read_instant(value, now_of() if _needs_now(value) else 0.0, day)))
            except TimeError as exc:
                errors.append(Error(code="bad_window", detail=str(exc), where=option))
    if errors:
        raise InputError(errors)
    data: dict[str, Any] = {
        "type": args.type,
        "owner": args.owner,
        "earliest_start_s": start,
        "latest_end_s": end,
        "params": params,
    }
    if args.priority is not None:
        data["priority"] = args.priority
    data.update(service)
    try:
        return msgspec.convert(data, TaskRequest)
    except msgspec.ValidationError as exc:
        detail, path = validation_place(exc)
        field = path.removeprefix("$.").split(".")[0].split("[")[0]
        where = {"latest_end_s": window_option, "earliest_start_s": window_option}.get(field, _OPTION_OF.get(field))
        raise InputError(Error(code="invalid_field", detail=detail, where=where or f"command line, {path}")) from None


# the option of each field of a TaskRequest the command line makes: where a refusal points
_OPTION_OF = {"type": "the task type", "owner": "--owner", "priority": "--priority", "params": "--param",
              "earliest_service_s": "--serve-from", "latest_service_s": "--serve-by"}  # fmt: skip


def request_id_of(args: argparse.Namespace) -> str:
    """``--request-id``, checked as the wire checks it, or a new random one."""
    if args.request_id is None:
        return uuid.uuid4().hex
    if not re.fullmatch(NAME_WHOLE, args.request_id):
        raise InputError(Error(code="invalid_field", where="--request-id",
                               detail=f"{args.request_id[:80]!r} is not a request id: {NAME_WORDS}"))  # fmt: skip
    return str(args.request_id)


def _needs_now(text: str) -> bool:
    """Only mission seconds (``0:900``) need not know the mission time now."""
    return not re.fullmatch(r"\d+:\d+", text.strip())


class Known:
    """What a client knows of the deployment's clock and day: from its state file, else from its
    launcher over the wire (``srv/clock``, asked once, when first needed), else nothing (peers
    started by hand: mission times only)."""

    def __init__(self, target: Target, client: Any) -> None:
        self.target, self.client = target, client
        self._told: Any = None
        self._asked = False

    def _ask(self) -> Any:
        if not self._asked:
            self._asked = True
            from .client import Told

            told = self.client.clock()
            self._told = told if isinstance(told, Told) else None
        return self._told

    @property
    def day(self) -> MissionDay | None:
        if self.target.running is not None:
            return self.target.day
        told = self._ask()
        return told.day if told is not None else None

    def clock(self) -> MissionClock | None:
        running = self.target.running
        if running is not None and running.epoch:
            return MissionClock(running.epoch, running.speed)
        told = self._ask()
        return told.clock if told is not None else None


def mission_now(target: Target, client: Any, known: Known | None = None) -> float:
    """The deployment's mission time now: from its clock (the state file, else its launcher's
    answer on srv/clock), else one snapshot."""
    clock = (known or Known(target, client)).clock()
    if clock is not None:
        return clock.now()
    snap = client.snapshot()
    if isinstance(snap, Rejected):
        raise InputError(snap.errors)
    return float(snap.pool.t_s)


def _submit(args: argparse.Namespace) -> int:
    # What is wrong with the request itself is said before any deployment is looked for (a broken
    # --file, a bad --request-id: exit 2 whether or not one runs); a window needs the deployment's clock.
    request_id = request_id_of(args)
    from_file = request_of(args, lambda: 0.0, None) if args.file is not None else None
    target = target_of(args)
    with client_of(target, args) as client:
        known = Known(target, client)
        day = known.day
        request = from_file or request_of(args, lambda: mission_now(target, client, known), day)
        statuses: queue.Queue[bytes] = queue.Queue()
        # subscribed before asking: the first decision may follow the answer within milliseconds
        sub = (
            None
            if args.no_wait
            else client.session.declare_subscriber(
                client.keys.of(topics.STATUS), lambda s: statuses.put(s.payload.to_bytes())
            )
        )
        reply = client.submit(request, request_id, attempts=max(1, args.attempts))
        if args.json:
            print(encode(reply).decode(), flush=True)
        if isinstance(reply, Rejected):
            _say_rejected(reply, args)
            return refusal_code(reply.errors)
        if not isinstance(reply, Accepted):
            print(f"error: an unexpected answer: {reply!r}", file=sys.stderr)
            return EXIT_FAILED
        window = say_span(request.earliest_start_s, request.latest_end_s, day)
        if not args.json:
            print(
                f"accepted: {reply.task_id} ({request.type} for {request.owner}, window {window})", flush=True
            )
        if args.no_wait:
            return EXIT_OK
        decision = first_decision(statuses, reply.task_id, args.wait)
        if sub is not None:
            sub.undeclare()
        if decision is None:  # the pool says where it stands
            return _undecided(client, reply.task_id, args, day)
    if args.json:
        print(encode(decision).decode())
    else:
        print(say_status(decision, day))
    return status_code(decision)


def first_decision(inbox: queue.Queue[bytes], task_id: str, wait_s: float) -> TaskStatus | None:
    """The first status of ``task_id`` past "accepted" that arrives within ``wait_s``."""
    deadline = time.monotonic() + wait_s
    while (left := deadline - time.monotonic()) > 0:
        try:
            payload = inbox.get(timeout=left)
        except queue.Empty:
            return None
        try:
            status = decode(payload, TaskStatus)
        except DecodeError:
            continue
        if status.task_id == task_id and status.state in DECIDED:
            return status
    return None


def status_code(status: TaskStatus) -> int:
    if status.state == "rejected":
        return 4
    return EXIT_OK if status.state in ("scheduled", "running", "done") else EXIT_FAILED


def say_status(status: TaskStatus, day: Any) -> str:
    """``scheduled: t3-GoTo, expected 10:01-10:03 (mission 1:00-3:00)`` or ``cancelled: t3-GoTo: why``."""
    text = f"{status.state}: {status.task_id}"
    if status.state in ("scheduled", "running") and status.expected_end_s is not None:
        text += f", expected {say_span(status.expected_start_s or status.t_s, status.expected_end_s, day)}"
    elif status.state in ("cancelled", "rejected", "done"):
        text += f" at {say_time(status.t_s, day)}"
    if status.reason:
        text += f": {annotate(status.reason, day)}"
    return text


def _undecided(client: Any, task_id: str, args: argparse.Namespace, day: Any) -> int:
    snap = client.snapshot()
    where = ""
    if isinstance(snap, Snapshot):
        held = next((p for p in snap.pool.tasks if p.task.id == task_id), None)
        if held is not None:
            where = f": it is {held.state}" + (f" ({annotate(held.reason, day)})" if held.reason else "")
    print(f"no decision about {task_id} within {args.wait:g} s{where}", file=sys.stderr)
    return EXIT_FAILED


def _say_rejected(reply: Rejected, args: argparse.Namespace) -> None:
    if args.json:
        return
    for e in reply.errors:
        place = f"{e.where}: " if e.where else ""
        print(f"rejected: {place}{e.detail} [{e.code}]", file=sys.stderr)


# -- cancel, status -------------------------------------------------------------
def _cancel(args: argparse.Namespace) -> int:
    if not re.fullmatch(NAME_WHOLE, args.task):  # no task has such an id: bad input, not a refusal
        raise InputError(Error(code="invalid_field", where="task",
                               detail=f"{args.task[:80]!r} is not a task id: {NAME_WORDS} "
                               "(opportune status lists them)"))  # fmt: skip
    target = target_of(args)
    with client_of(target, args) as client:
        reply = client.cancel(args.task, args.reason)
    if args.json:
        print(encode(reply).decode())
    if isinstance(reply, Rejected):
        _say_rejected(reply, args)
        return refusal_code(reply.errors)
    if not args.json:
        print(f"cancelled: {args.task}")
    return EXIT_OK


def _status(args: argparse.Namespace) -> int:
    target = target_of(args)
    with client_of(target, args) as client:
        snap = client.snapshot()
        if isinstance(snap, Snapshot) and not snap.rejected:  # a robot's: its user layer keeps the refused
            if client.may_ask(topics.USER_SERVICE):
                history = client.history()
                if isinstance(history, History):
                    snap = msgspec.structs.replace(snap, rejected=history.rejected)
            elif not args.json:  # (the observer identity reads the pool; srv/user takes submits)
                print(f"(the requests refused before the pool held them are the user layer's, which the "
                      f"{client.identity} identity may not ask)", file=sys.stderr)  # fmt: skip
        day = Known(target, client).day if not isinstance(snap, Rejected) and not args.json else None
    if isinstance(snap, Rejected):
        if args.json:
            print(encode(snap).decode())
        _say_rejected(snap, args)
        return refusal_code(snap.errors)
    if args.json:
        print(encode(snap).decode())
        return EXIT_OK
    for line in status_lines(snap, day):
        print(line)
    return EXIT_OK


def said_request(r: TaskRequest, day: Any) -> str:
    """A request as asked, in a line: ``Transport for Ann, window 10:01-10:30 (...), priority 4, object=Box``."""
    text = f"{r.type} for {r.owner}, window {say_span(r.earliest_start_s, r.latest_end_s, day)}"
    if r.earliest_service_s is not None:
        text += f", served from {say_time(r.earliest_service_s, day)}"
    if r.latest_service_s is not None:
        text += f", served by {say_time(r.latest_service_s, day)}"
    if r.priority is not None:
        text += f", priority {r.priority}"
    params = ", ".join(f"{k}={v}" for k, v in r.params.items())
    return f"{text}, {params}" if params else f"{text}, no parameters"


def status_lines(snap: Snapshot, day: Any) -> list[str]:
    pool, sched, state = snap.pool, snap.schedule, snap.state
    lines = [f"robot {pool.robot} at {say_time(pool.t_s, day)}"]
    if day is not None:
        lines[0] += f"; {day.describe()}"
    if state is not None:
        running = (
            f", running {state.running.subtask_id} ({100 * state.running.progress:.0f} %)"
            if state.running
            else ", idle"
        )
        held = f", holding {', '.join(state.held_objects)}" if state.held_objects else ""
        lines.append(f"  at {state.location}{running}{held}")
    lines.append(f"pool: {plural(len(pool.tasks), 'task')}")
    for p in pool.tasks:
        r = p.task.request
        eta = (
            f" expected {say_span(p.expected_start_s or 0, p.expected_end_s, day)}"
            if p.expected_end_s is not None
            else ""
        )
        if p.expected_late_s and p.state in ("scheduled", "running"):  # a soft window passed
            eta += f", expected {minutes_late(p.expected_late_s)} min late"
        why = f" ({annotate(p.reason, day)})" if p.reason else ""
        lines.append(f"  {p.task.id:<22} {p.state:<9} {r.type} for {r.owner}{eta}{why}")
    if snap.rejected:
        lines.append(f"rejected: {plural(len(snap.rejected), 'request')} (refused before the pool held them)")
    for kept in snap.rejected:
        asked = said_request(kept.request, day)
        lines.append(f"  {kept.task_id or '(no id)':<22} rejected  {asked} at {say_time(kept.t_s, day)}")
        for fault in kept.errors:
            place = f"{fault.where}: " if fault.where else ""
            lines.append(f"      {place}{annotate(fault.detail, day)} [{fault.code}]")
    lines.append(f"schedule (computed at {say_time(sched.computed_at_s, day)}):")
    for e in sched.entries:
        lines.append(f"  {say_span(e.start_s, e.end_s, day):<34} {e.subtask_id}")
    return lines
