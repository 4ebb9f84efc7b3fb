"""The refused requests a user layer keeps (components/user/history.py): whole, bounded, wire-safe."""

from __future__ import annotations

from opportune.components.user.history import Rejections
from opportune.schemas.codec import decode, encode
from opportune.schemas.common import Error
from opportune.schemas.requests import History
from opportune.schemas.task import TaskRequest

ASKED = TaskRequest(type="Transport", owner="Ann", earliest_start_s=60, latest_end_s=1800, params={"object": "Box"})
FAULT = Error(code="missing_parameter", detail="Transport needs parameter 'from'", where="request.params")


def test_each_refusal_is_kept_whole_and_the_history_goes_on_the_wire():
    kept = Rejections()
    kept.keep("t3-Transport", ASKED, [FAULT], 120)
    history = kept.history()
    assert decode(encode(history), History) == history  # what srv/user sends decodes strictly
    (one,) = history.rejected
    assert (one.task_id, one.request, one.errors, one.t_s) == ("t3-Transport", ASKED, [FAULT], 120)


def test_only_the_newest_are_kept_and_an_id_the_wire_cannot_carry_is_dropped():
    kept = Rejections(keep=3)
    for k in range(5):
        kept.keep(f"t{k}-GoTo", ASKED, [FAULT], k)
    assert [r.task_id for r in kept.history().rejected] == ["t2-GoTo", "t3-GoTo", "t4-GoTo"] and len(kept) == 3
    kept.keep("t9-" + "X" * 80, ASKED, [FAULT], 9)  # longer than any name: kept, without the id
    assert kept.history().rejected[-1].task_id is None
