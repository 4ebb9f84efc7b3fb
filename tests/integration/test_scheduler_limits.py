"""The scheduler peer keeps its promise for any request (issue 14), real peers.

A client on the network sends the deployment's scheduler requests no task
layer would: a map of 10,000 locations (refused at once, ``too_large``, the
sizes and the limit named), and a pool whose search overruns its time limit
(stopped at its deadline, answered with the best schedule found, which the
validator accepts).  Meanwhile the deployment's own task is scheduled: the
ordering is what is checked (it is scheduled before the overrunning solve
is answered), not a time; ``opportune bench limits`` measures the times.
"""

from __future__ import annotations

import threading

import msgspec
import pytest

from opportune.components.bench.limits_bench import case_request
from opportune.components.domain.building import find_map
from opportune.components.verify.validator import validate_reply
from opportune.schemas import topics
from opportune.schemas.codec import decode
from opportune.schemas.requests import Accepted
from opportune.schemas.solve import CheckFailed, SolveReply, SolveRequest, TimeLimitFeasible
from opportune.schemas.task import TaskRequest

pytestmark = pytest.mark.slow  # every test here starts processes

GOTO = TaskRequest(type="GoTo", owner="Grace", latest_end_s=3600, params={"room": "Lab"})


def _ask(layers, request: SolveRequest, out: list) -> None:
    session = layers.launch.session
    for reply in session.get(layers.launch.keys.of(topics.SOLVE_SERVICE), payload=msgspec.json.encode(request), timeout=30):
        out.append(decode(reply.ok.payload.to_bytes(), SolveReply) if reply.ok is not None else reply.err)
        return


def test_a_map_too_large_for_the_scheduler_is_refused_naming_sizes_and_limits(layers):
    out: list = []
    _ask(layers, case_request("city", 0), out)
    (reply,) = out
    assert isinstance(reply, SolveReply) and isinstance(reply, CheckFailed)
    assert [e.code for e in reply.errors] == ["too_large"] and reply.errors[0].where == "map.locations"
    assert "10000 locations" in reply.detail and "(2000)" in reply.detail


def test_an_overrunning_solve_is_stopped_and_the_deployments_own_task_is_scheduled_meanwhile(layers):
    big = msgspec.structs.replace(case_request("overrun", 400), request_id="outsider")
    out: list = []
    asker = threading.Thread(target=_ask, args=(layers, big, out))
    asker.start()
    reply = layers.submit(GOTO)
    assert isinstance(reply, Accepted), reply
    own = reply.task_id
    layers.until("the deployment's own task scheduled", lambda: any(
        s.state in ("scheduled", "running", "done") for s in layers.of(own)), timeout_s=30)  # fmt: skip
    answered_first = bool(out)
    asker.join(30)
    assert not answered_first, "the deployment's own task waited for the outsider's solve"
    (solved,) = out
    assert isinstance(solved, SolveReply), solved
    # Stopped at its deadline by the worker, or (since the searches read the clock on large pools,
    # issue 28) ended by the solver itself at its limit: either way the best schedule found, valid.
    # The worker's stop alone is tests/integration/test_scheduler_worker.py's.
    assert solved.request_id == "outsider"
    assert isinstance(solved, TimeLimitFeasible) and len(solved.entries) == 400
    assert validate_reply(big.subtasks, find_map("office"), big.state, big.now_s, solved) == []
