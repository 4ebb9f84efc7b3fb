"""Solving in a worker process that is stopped at its deadline.

The solver keeps its time limit where it can (the MIP is skipped when it
could not be set up in time, HiGHS gets what is left); a part that overruns
anyway (a search on a large pool, a model that grows past what was
estimated) must not hold the caller, or the next one, past the promise.  So
solves run in worker processes: a worker tells the parent every schedule it
finds on the way (the heuristic's start, the search's best) and its final
reply; at the deadline (the time limit, plus a grace) the parent stops it
with SIGKILL and answers with the best schedule told so far
(``time_limit_feasible``), or ``time_limit_no_solution`` when there was none.
A worker's address space is capped (``RLIMIT_AS``), so a solve that would
grow past the scheduler's memory fails in its own process (``out_of_memory``)
and nothing else does; and it ends itself a second after a deadline
(``SIGALRM``), so not even a parent killed with SIGKILL leaves it solving.

A scheduler peer keeps its workers (:class:`Workers`): a solve is a pipe's
round trip, and only a worker that was stopped is replaced.  The command
line starts one for its one solve (:func:`solve_before`).  :func:`context`
gives the processes: ``"forkserver"`` for a peer (it has a Zenoh session, and
a process with one must not fork: the fork server is a fresh interpreter with
the solver imported once, from which each worker forks), ``"fork"`` for the
command line (no session).
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.context
import resource
import signal
import threading
import time
from multiprocessing.connection import Connection
from typing import Any

import msgspec

from opportune.schemas.common import Error
from opportune.schemas.map import Location, Map
from opportune.schemas.solve import NoSolutionInTime, SolveOptions, SolveReply, SolveRequest, SolverError
from opportune.schemas.state import RobotState
from opportune.schemas.task import Subtask

# What the fork server imports once, so that a worker starts solving at once.
PRELOAD = ["__main__", "opportune.components.scheduler", "pyomo.contrib.appsi.solvers.highs"]


def context(kind: str = "forkserver") -> multiprocessing.context.BaseContext:
    ctx = multiprocessing.get_context(kind)
    if kind == "forkserver":
        ctx.set_forkserver_preload(PRELOAD)
    return ctx


def start_server() -> threading.Thread:
    """Start the fork server (a fresh interpreter importing the solver: the slow part
    of a scheduler's start) on a thread of its own, so it overlaps the peer's other
    setup; join the thread before the first worker is made."""
    from multiprocessing import forkserver

    context("forkserver")
    thread = threading.Thread(target=forkserver.ensure_running, name="fork server", daemon=True)
    thread.start()
    return thread


class Worker:
    """One worker process: solves the requests it is sent, one at a time.

    ``once``: it solves one request and ends (the command line's, from a fork);
    else it waits for the next, so a scheduler peer pays the process's start
    only when a worker was stopped (a solve is then a pipe's round trip, a
    millisecond, not the 10 to 50 ms of a new process)."""

    def __init__(self, ctx: multiprocessing.context.BaseContext, memory_mb: int, once: bool = False) -> None:
        self.memory_mb = memory_mb
        self.conn, theirs = ctx.Pipe(duplex=True)
        self.process = ctx.Process(  # type: ignore[attr-defined]
            target=_serve, args=(theirs, memory_mb, once), name="scheduler worker", daemon=True
        )
        self.process.start()
        theirs.close()
        self.solves = 0

    def solve(self, request: SolveRequest, deadline: float, limit: float) -> tuple[SolveReply, bool]:
        """The reply by ``deadline``, and whether this worker can take another request
        (False: it was stopped at the deadline, ran out of memory, or died)."""
        started = time.monotonic()
        best: SolveReply | None = None
        self.solves += 1
        try:
            self.conn.send((msgspec.json.encode(request), deadline - started))
            while (left := deadline - time.monotonic()) > 0:
                if not self.conn.poll(left):
                    break
                kind, body = self.conn.recv()
                if kind == "final":
                    return msgspec.json.decode(body, type=SolveReply), True
                if kind == "progress":
                    best = msgspec.json.decode(body, type=SolveReply)
                elif kind == "memory":
                    return _out_of_memory(request, self.memory_mb), False
                elif kind == "crashed":
                    return _crashed(request, body.decode(errors="replace")), False
        except (EOFError, OSError):  # the worker died without a word: killed from outside, or crashed hard
            self.process.join(1.0)
            return _died(request, self.process.exitcode, self.memory_mb), False
        return _stopped(request, best, limit, time.monotonic() - started, ""), False

    def stop(self) -> None:
        if self.process.is_alive():
            self.process.kill()
        self.process.join()
        self.conn.close()


class Workers:
    """Up to ``size`` worker processes for a peer's solves, from any thread: an idle
    one takes a request; one that had to be stopped is replaced by a new one."""

    RETIRE_AFTER = 500  # solves: a worker's heap only grows, so it is renewed now and then

    def __init__(self, ctx: multiprocessing.context.BaseContext, size: int, memory_mb: int) -> None:
        self.ctx, self.size, self.memory_mb = ctx, size, memory_mb
        self.idle: list[Worker] = []
        self.lock = threading.Lock()

    def warm(self) -> None:
        """Start the fork server (it imports the solver once) and every worker, each
        with one tiny solve (a first solve pays for caches the next ones find)."""
        started = [Worker(self.ctx, self.memory_mb) for _ in range(self.size)]
        for w in started:
            w.solve(_WARM_UP, time.monotonic() + 30, _WARM_UP.options.time_limit_s)
        with self.lock:
            self.idle.extend(started)

    def solve(self, request: SolveRequest, deadline: float, limit: float | None = None) -> SolveReply:
        limit = request.options.time_limit_s if limit is None else limit
        if deadline <= time.monotonic():
            return _stopped(request, None, limit, 0.0, "it waited past its deadline behind other solves")
        with self.lock:
            worker = self.idle.pop() if self.idle else None
        if worker is None or not worker.process.is_alive():
            worker = Worker(self.ctx, self.memory_mb)
        reply, reusable = worker.solve(request, deadline, limit)
        if reusable and worker.solves < self.RETIRE_AFTER:
            with self.lock:
                self.idle.append(worker)
        else:
            worker.stop()
        return reply

    def close(self) -> None:
        with self.lock:
            idle, self.idle = self.idle, []
        for worker in idle:
            worker.stop()


_WARM_UP = SolveRequest(
    request_id="warm-up",
    map=Map(name="warm-up", locations=[Location(name="A")], edges=[]),
    subtasks=[Subtask(id="w.1", task_id="w", type="Visit", owner="warm-up", start_location="A", end_location="A",
                      earliest_start_s=0, latest_end_s=3600, priority=1, operation_s=60)],  # fmt: skip
    state=RobotState(location="A"),
    now_s=0,
    options=SolveOptions(time_limit_s=5),
)


def solve_before(
    request: SolveRequest,
    deadline: float,
    ctx: multiprocessing.context.BaseContext,
    memory_mb: int,
    *,
    time_limit_s: float | None = None,
) -> SolveReply:
    """The reply to ``request``, by ``deadline`` (``time.monotonic()``) at the latest,
    from a worker of its own that ends with it (the command line's way)."""
    limit = request.options.time_limit_s if time_limit_s is None else time_limit_s
    if deadline <= time.monotonic():
        return _stopped(request, None, limit, 0.0, "it waited past its deadline behind other solves")
    worker = Worker(ctx, memory_mb, once=True)
    try:
        return worker.solve(request, deadline, limit)[0]
    finally:
        worker.stop()


def _serve(conn: Connection, memory_mb: int, once: bool) -> None:
    """A worker: solve each request sent, telling the parent each schedule found and the reply."""
    limit = memory_mb * 1024 * 1024
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    signal.signal(signal.SIGALRM, signal.SIG_DFL)  # its default ends the process
    from opportune.components.scheduler.solve import solve_request

    while True:
        try:
            payload, budget_s = conn.recv()
        except (EOFError, OSError):  # the parent is gone
            return
        # Never outlive the deadline, even if the parent is gone meanwhile.
        signal.setitimer(signal.ITIMER_REAL, max(0.0, budget_s) + 1.0)
        request = msgspec.json.decode(payload, type=SolveRequest)

        def progress(reply: SolveReply, rid: str = request.request_id) -> None:
            conn.send(("progress", msgspec.json.encode(msgspec.structs.replace(reply, request_id=rid))))

        try:
            reply = solve_request(request, progress)
        except MemoryError:
            conn.send(("memory", b""))
            return  # a process that ran out of memory is not trusted with another solve
        except Exception as exc:  # a bug in the solver is reported to the caller, never silence
            conn.send(("crashed", f"{type(exc).__name__}: {exc}".encode()))
            return
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
        conn.send(("final", msgspec.json.encode(reply)))
        if once:
            return


def _base(request: SolveRequest) -> dict[str, Any]:
    return {
        "request_id": request.request_id,
        "time_unit_s": request.options.time_unit_s,
        "now_s": request.now_s,
    }


def _stopped(request: SolveRequest, best: SolveReply | None, limit: float, ran_s: float, why: str) -> SolveReply:
    why = why or f"the solve was stopped at its deadline, {ran_s:.1f} s after it started (time limit {limit:g} s)"
    if best is not None:
        return msgspec.structs.replace(
            best, detail=f"{why}: the best schedule found by then ({best.method})", solve_time_s=ran_s
        )
    return NoSolutionInTime(
        detail=f"{why}, before any schedule was found",
        method="deadline",
        solve_time_s=ran_s,
        **_base(request),
    )


def _out_of_memory(request: SolveRequest, memory_mb: int) -> SolveReply:
    detail = f"the solve needed more than this scheduler's {memory_mb} MB and was stopped"
    return SolverError(
        detail=detail,
        errors=[Error(code="out_of_memory", detail=detail, where="request")],
        method="deadline",
        **_base(request),
    )


def _crashed(request: SolveRequest, what: str) -> SolveReply:
    return SolverError(
        detail=f"the solver failed: {what}"[:2000],
        errors=[Error(code="solver_crashed", detail=what[:2000], where="request")],
        method="deadline",
        **_base(request),
    )


def _died(request: SolveRequest, code: int | None, memory_mb: int) -> SolveReply:
    signalled = code is not None and code < 0
    how = f"by signal {signal.Signals(-code).name}" if signalled and code else f"with exit code {code}"
    return _crashed(request, f"the worker process ended {how} before it answered (memory bound {memory_mb} MB)")
