"""The scheduler as a Zenoh peer: a stateless queryable on ``srv/solve``.

A query carries a :class:`SolveRequest` (JSON); the reply is the
:class:`SolveReply`, or ``reply_err`` with an :class:`Error` when the payload
does not decode.  Solving may take up to ``options.time_limit_s``, so it runs
on a worker thread: never in the Zenoh callback (which would stall the
session), and not on the main loop either, so several robots' requests can be
in flight at once (``workers``).

    python -m opportune.components.scheduler.peer --config '{"robot": "r1", "name": "scheduler"}'
"""

from __future__ import annotations

import logging
import sys
from concurrent.futures import ThreadPoolExecutor
from typing import Annotated, Any

import msgspec
import zenoh

from opportune.components.runtime.config import PeerConfig
from opportune.components.runtime.peer import Runtime, serve
from opportune.schemas.codec import DecodeError, decode, encode
from opportune.schemas.common import Error
from opportune.schemas.solve import SolveReply, SolveRequest

log = logging.getLogger("opportune.scheduler")
JSON = "application/json"


class SchedulerConfig(PeerConfig, kw_only=True, forbid_unknown_fields=True):
    workers: Annotated[int, msgspec.Meta(ge=1, le=16)] = 1


class SchedulerPeer:
    def __init__(self, rt: Runtime, config: SchedulerConfig) -> None:
        self.rt = rt
        self.pool = ThreadPoolExecutor(max_workers=config.workers, thread_name_prefix="solve")
        self.queryable = rt.session.declare_queryable(rt.keys.solve_service(), rt.enqueue("solve"))

    def handle(self, kind: str, query: Any) -> None:
        payload = query.payload
        try:
            request = decode(payload.to_bytes() if payload is not None else b"", SolveRequest)
        except DecodeError as exc:
            self.rt.reject("a solve request", exc)
            query.reply_err(encode(exc.error), encoding=JSON)
            return
        self.pool.submit(self._solve, query, request)

    def _solve(self, query: zenoh.Query, request: SolveRequest) -> None:
        from opportune.components.scheduler import solve_request

        try:
            reply: SolveReply = solve_request(request)
        except Exception as exc:  # the scheduler reports its errors; anything else is a bug, answered
            log.exception("solve %s failed", request.request_id)
            query.reply_err(
                encode(Error(code="solver_crashed", detail=str(exc), where=request.request_id)),
                encoding=JSON,
            )
            return
        log.info(
            "%s: %d subtasks -> %s, %d entries, %.3f s",
            request.request_id,
            len(request.subtasks),
            reply.solution_type,
            len(reply.entries),
            reply.solve_time_s + reply.build_time_s,
        )
        query.reply(
            self.rt.keys.solve_service(),
            encode(reply),
            encoding=zenoh.Encoding(JSON).with_schema("opportune.SolveReply"),
        )

    def tick(self) -> None:
        pass

    def close(self) -> None:
        # Let a solve under way finish and reply; queued ones are dropped.
        self.pool.shutdown(wait=True, cancel_futures=True)


def main(argv: list[str] | None = None) -> int:
    # Import the solver before declaring readiness, so the first request is not
    # slowed by Pyomo's import.
    import opportune.components.scheduler  # noqa: F401

    return serve(argv, SchedulerConfig, "scheduler", SchedulerPeer)


if __name__ == "__main__":
    sys.exit(main())
