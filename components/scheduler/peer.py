"""The scheduler as a layer peer: a stateless queryable on ``srv/solve``.

Role ``above`` ``srv/solve``: a query carries a :class:`SolveRequest`; the
reply is the :class:`SolveReply`, or ``reply_err`` with an :class:`Error` when
the payload does not decode (the layer API's one answering path).

What the deployment lets it take on (``limits``, :class:`~.limits.SolveLimits`:
the largest time limit, pool and map a request may ask for) and what a
request would cost to build (:func:`~.limits.estimate`) are checked first, on
the main loop: a request that cannot fit is answered at once,
``check_failed`` with ``too_large`` errors naming the sizes and the limits.
The others are solved in worker processes (worker.py), up to ``workers`` at
once, each supervised from a thread (never in the Zenoh callback,
never on the main loop), and answered by their deadline: the time limit from
when the request arrived, plus ``limits.grace_s``.  A solve past it is
stopped and answered with the best schedule it had found, so one request
never holds the scheduler past its own promise, nor the next caller longer.

    python -m opportune.components.scheduler.peer --config '{"robot": "r1", "name": "scheduler"}'
"""

from __future__ import annotations

import logging
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Annotated

import msgspec
import zenoh

from opportune.layer import Layer, LayerConfig, Link, answers, run_layer
from opportune.schemas import topics
from opportune.schemas.common import Error
from opportune.schemas.solve import SolveReply, SolveRequest, entries_of

from . import worker
from .limits import SolveLimits, refusals, refused

log = logging.getLogger("opportune.scheduler")


# its one role, typed by its topic: mypy checks the handler and its replies against it
SOLVE = answers(topics.SOLVE_SERVICE)  # above: solve requests, answered with a schedule or why not


class SchedulerConfig(LayerConfig, kw_only=True, forbid_unknown_fields=True):
    # solves at once, each in its own worker process (two: one long solve does not hold the next caller)
    workers: Annotated[int, msgspec.Meta(ge=1, le=16)] = 2
    limits: SolveLimits = SolveLimits()
    ROLES = {"above": SOLVE}


Config = SchedulerConfig


class SchedulerPeer(Layer):
    Config = SchedulerConfig

    def __init__(self, link: Link, config: SchedulerConfig) -> None:
        super().__init__(link, config)
        self.limits = config.limits
        # this process has a Zenoh session: never fork it; the workers come from a fork server
        (_SERVER or worker.start_server()).join()
        self.workers = worker.Workers(worker.context("forkserver"), config.workers, self.limits.max_memory_mb)
        self.workers.warm()  # before the token: the first solve does not wait for an import
        self.pool = ThreadPoolExecutor(max_workers=config.workers, thread_name_prefix="solve")
        link.answer(SOLVE, self.on_request)

    def on_request(self, request: SolveRequest, query: zenoh.Query) -> SolveReply | None:
        arrived = time.monotonic()  # the deadline counts from here, also while it waits for a worker
        errors = refusals(request, self.limits)
        if errors:
            self.link.rt.reject(f"solve {request.request_id} (too large)", "; ".join(e.detail for e in errors))
            return refused(request, errors)
        self.pool.submit(self._solve, query, request, arrived)
        return None  # answered by the worker's supervisor

    def _solve(self, query: zenoh.Query, request: SolveRequest, arrived: float) -> None:
        deadline = arrived + request.options.time_limit_s + self.limits.grace_s
        try:
            reply = self.workers.solve(request, deadline)
        except Exception as exc:  # the supervision itself failed (no process could start): answered
            log.exception("solve %s failed", request.request_id)
            error = Error(code="solver_crashed", detail=str(exc)[:500], where=request.request_id)
            self.link.reply_error(SOLVE, query, error)
            return
        log.info(
            "%s: %d subtasks -> %s, %d entries, %.3f s (answered after %.3f s)",
            request.request_id,
            len(request.subtasks),
            reply.solution_type,
            len(entries_of(reply)),
            reply.solve_time_s + reply.build_time_s,
            time.monotonic() - arrived,
        )
        self.link.reply(SOLVE, query, reply)

    def close(self) -> None:
        # Solves under way are answered (each by its deadline); queued ones are dropped.
        self.pool.shutdown(wait=True, cancel_futures=True)
        self.workers.close()


_SERVER: threading.Thread | None = None  # the fork server's start, begun by main() before the session


def main(argv: list[str] | None = None) -> int:
    global _SERVER
    _SERVER = worker.start_server()  # it imports the solver while the session opens
    return run_layer(argv, SchedulerPeer, "scheduler")


if __name__ == "__main__":
    sys.exit(main())
